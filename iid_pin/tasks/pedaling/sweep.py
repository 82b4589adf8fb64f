"""The pedaling study's part of a sweep: the cadence/power/grade condition kind (the seed's table), its
summary columns and findings (the comparison figures: figures.sweep_figures)."""

from dataclasses import dataclass
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import read_toml
from iid_pin.registry import ConditionKind

#: the Markdown table's headline columns: (summary key, header)
MARKDOWN_COLUMNS = (("criterion", "criterion value"), ("peak_crank_moment", "peak M (N m)"),
                    ("peak_after_tdc", "at (deg after TDC)"), ("pedal_angle_range", "pedal-angle range (deg)"),
                    ("knee_flexion_bdc", "knee at BDC (deg)"), ("peak_activation", "max f/N"))


@dataclass(frozen=True)
class Condition:
    """One row of the seed's table: cadence (rpm), power (W) and the grade (rise over run, 0.048 = 4.8 %)."""

    name: str
    cadence: float
    power: float
    grade: float
    description: str

    kind = "pedaling"
    columns = ("set_cadence [rpm]", "set_power [W]", "set_grade [1]")

    def overrides(self) -> list[str]:
        """Where the condition goes in the base problem."""
        return [f"parameters.cadence.value={self.cadence!r}", f"parameters.power.value={self.power!r}",
                f"model.grade={self.grade!r}"]

    def cells(self) -> list[str]:
        return [f"{self.cadence:g}", f"{self.power:g}", f"{self.grade:g}"]


def read_condition(name: str, t) -> Condition:
    """``cadence`` and ``power`` (required), ``grade`` and ``description``."""
    cadence = t.number("cadence", required=True)
    power = t.number("power", required=True)
    grade = t.number("grade", 0.0, low=-0.5, high=0.5)
    description = t.string("description", "")
    t.finish()
    if cadence <= 0:
        raise t.error("cadence", f"must be > 0 rpm, got {cadence:g}")
    if power <= 0:
        raise t.error("power", f"must be > 0 W, got {power:g}")
    return Condition(name, cadence, power, grade, description)


def check_base(problem: Path, file) -> None:
    """The cadence and power conditions set [parameters.cadence] and [parameters.power]: they must be there."""
    data, _ = read_toml(problem)
    for name in ("cadence", "power"):
        if not isinstance(data.get("parameters", {}).get(name), dict):
            raise UserError(f"the base problem {problem} has no [parameters.{name}]: the conditions set its value",
                            file=file, key="study.problem")


def findings(rows: list) -> list:
    """Per condition: the criterion with the largest and the smallest peak crank moment (and where), the
    spread of the pedal-angle ranges."""
    notes = []
    for condition in dict.fromkeys(r.condition for r in rows):
        solved = [r for r in rows if r.condition == condition and r.converged and "peak_crank_moment" in r.values]
        if not solved:
            continue
        high = max(solved, key=lambda r: r.values["peak_crank_moment"])
        low = min(solved, key=lambda r: r.values["peak_crank_moment"])
        ranges = [r.values["pedal_angle_range"] for r in solved if "pedal_angle_range" in r.values]
        angles = [r.values["peak_after_tdc"] for r in solved if "peak_after_tdc" in r.values]
        note = (f"{condition}: peak crank moment highest with {high.criterion} ({high.values['peak_crank_moment']:.1f} "
                f"N m at {high.values.get('peak_after_tdc', float('nan')):.0f} deg after TDC), lowest with "
                f"{low.criterion} ({low.values['peak_crank_moment']:.1f} N m at "
                f"{low.values.get('peak_after_tdc', float('nan')):.0f} deg)")
        if angles:
            note += f"; peaks at {min(angles):.0f}-{max(angles):.0f} deg after TDC"
        if ranges:
            note += f"; pedal-angle range {min(ranges):.0f}-{max(ranges):.0f} deg"
        notes.append(note)
    return notes


CONDITION_KIND = ConditionKind(keys=("cadence", "power", "grade"), label="cadence/power", read=read_condition,
                               check_base=check_base, markdown_columns=MARKDOWN_COLUMNS, findings=findings)
