"""Scaling of a human model to a subject's height and mass (the math only, no I/O).

Geometric similarity, as used by OpenSim's scale tool without markers and by the seed's AnyBody
"length-mass" scaling law:

- lengths (joint offsets, centre-of-mass offsets, muscle path points, optimal fibre and tendon slack
  lengths) scale with the height ratio ``s_L = H / H_ref``;
- masses scale with the mass ratio ``s_M = M / M_ref``;
- inertias about the segment centre of mass scale with ``s_M * s_L**2`` (I = m * r**2);
- muscle strengths (max isometric force) scale with ``s_M ** (2/3)``: force goes with the
  physiological cross-section (a length squared) and, at constant density, length ~ mass**(1/3).
  Scaling forces by ``s_L**2`` instead would make strength independent of body mass for a given
  height; the mass-based law keeps strength per body weight ~ s_M**(-1/3), as in allometric data.
- pennation angles, max contraction velocity (in optimal fibre lengths per second) and joint
  ranges are dimensionless and do not change.
"""

from __future__ import annotations

from dataclasses import dataclass

from iid_pin.base.errors import UserError


@dataclass(frozen=True)
class ScaleFactors:
    """Multipliers from the reference model to the subject."""

    length: float = 1.0
    mass: float = 1.0

    @property
    def inertia(self) -> float:
        """Multiplier of inertia tensors about the centre of mass."""
        return self.mass * self.length**2

    @property
    def force(self) -> float:
        """Multiplier of muscle max isometric forces: mass ratio ** (2/3)."""
        return self.mass ** (2.0 / 3.0)

    @property
    def is_identity(self) -> bool:
        return self.length == 1.0 and self.mass == 1.0


def scale_factors(
    reference_height: float,
    reference_mass: float,
    height: float | None = None,
    mass: float | None = None,
    source: str | None = None,
) -> ScaleFactors:
    """Scale factors from the reference (height m, mass kg) to a subject; None keeps the reference value."""
    for key, value in (("subject_height", height), ("subject_mass", mass)):
        if value is not None and not (float(value) > 0.0 and float(value) < float("inf")):
            raise UserError(f"{key} must be a positive finite number, got {value!r}", file=source, key=key)
    if not (reference_height > 0 and reference_mass > 0):
        raise UserError(
            "the model's <iid_reference height=.. mass=..> must be positive", file=source, key="iid_reference"
        )
    s_len = 1.0 if height is None else float(height) / float(reference_height)
    s_mass = 1.0 if mass is None else float(mass) / float(reference_mass)
    return ScaleFactors(length=s_len, mass=s_mass)
