"""The study file of a sweep (TOML, read as strictly as problem files): a base problem, the conditions and the
criteria. A condition is a generic list of problem-file overrides (``set``) or of a kind a task registers
(``registry().condition_kinds``: the pedaling study's cadence, power and grade); without ``[criteria]`` the
one criterion is the base problem's objective. Every (condition, criterion) pair is one case: the base problem with ``--set`` overrides, whose effective text (and
so its SHA-256) says exactly what was solved. See docs/problem_format.md, "Sweeps"."""

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.problem.spec import ProblemSpec, load_problem
from iid_pin.base.toml_reader import Table, read_toml, suggest
from iid_pin.problem.toml_writer import value_text
from iid_pin.registry import registry

EXPONENTS = (1, 5)                       # the seed's p, q ∈ {1, ..., 5}
CRITERION_TERMS = ("muscle_activity", "max_max")
KEPT_OBJECTIVE_KEYS = ("weight", "muscles", "normalize")   # what a criterion keeps of the base objective
_NAME = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True)
class SetCondition:
    """A generic condition: problem-file overrides (``KEY=VALUE``, as ``--set`` takes them), e.g. a start point."""

    name: str
    sets: tuple
    description: str
    kind = "set"
    columns = ("set",)

    def overrides(self) -> list[str]:
        return list(self.sets)

    def cells(self) -> list[str]:
        """The summary CSV's cells of the condition (under ``columns``)."""
        return ["; ".join(self.sets)]


@dataclass(frozen=True)
class Criterion:
    """The seed's F = (1/T) ∫ [(Σ (f/N)^p)^(1/p)]^q dt, or max-max (p = q = None)."""

    p: int | None
    q: int | None

    @property
    def name(self) -> str:
        """For file names and tables: p2q3, maxmax."""
        return "maxmax" if self.p is None else f"p{self.p}q{self.q}"

    @property
    def label(self) -> str:
        """For figures: "p = 2, q = 3", "max-max"."""
        return "max-max" if self.p is None else f"p = {self.p}, q = {self.q}"

    def overrides(self, index: int, base: dict) -> list[str]:
        """The base problem's objective ``index`` replaced by this criterion (keeping its weight and muscles)."""
        entry = {k: v for k, v in base.items() if k in KEPT_OBJECTIVE_KEYS}
        entry |= {"term": "max_max"} if self.p is None else {"term": "muscle_activity", "p": self.p, "q": self.q}
        return [f"objective.{index}={value_text(entry)}"]


@dataclass(frozen=True)
class BaseCriterion:
    """The base problem's own objective, unchanged (a study without ``[criteria]``)."""

    p = None
    q = None
    name = "base"
    label = "base objective"

    def overrides(self, index, base) -> list[str]:
        return []


@dataclass(frozen=True)
class Study:
    """A checked study file. ``conditions`` are those to run, in order; ``overrides`` apply to every case."""

    path: Path
    name: str
    description: str
    problem: Path
    conditions: list
    criteria: list
    overrides: list
    objective_index: int | None      # None: no [criteria], the base objective is kept
    base_objective: dict
    workers: int
    warm_start: bool
    case_time_limit: float | None = None     # s per case (None: none); see sweep/run.py, Faults
    memory_limit: float | None = None        # GB per worker process of our LocalCluster (None: Dask's share)

    @property
    def kind(self) -> str:
        """The conditions' kind: "set" (overrides) or a registered one, e.g. "pedaling" (cadence/power)."""
        return self.conditions[0].kind


@dataclass(frozen=True)
class Case:
    """One problem of the sweep: its spec (plain data, sent to a worker) and the hash of its effective text."""

    name: str
    condition: object              # a SetCondition or a registered kind's condition
    criterion: Criterion | BaseCriterion
    spec: ProblemSpec
    sha256: str

    def identity(self, study: Study) -> dict:
        """What the result file records about the case (``/case``)."""
        return {"study": study.name, "case": self.name, "condition": self.condition.name,
                "criterion": self.criterion.name, "problem_sha256": self.sha256}


def text_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _exponents(t: Table, key: str) -> list:
    values = t.raw(key, [])
    if not isinstance(values, list):
        raise t.error(key, f"must be a list of integers, e.g. [1, 2, 3], got {values!r}")
    low, high = EXPONENTS
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int):
            raise t.error(key, f"must be integers (the seed's {low}..{high}), got {v!r}")
        if not low <= v <= high:
            raise t.error(key, f"{key} = {v} is outside its range {low}..{high}")
    if len(set(values)) != len(values):
        raise t.error(key, f"names a value twice: {values}")
    return values


def _criteria(root: Table) -> tuple[list, str | None]:
    """The criteria, and the name of the base objective they replace (None: find it by its term); without
    ``[criteria]``, the base problem's objective as it is."""
    if "criteria" not in root.data:
        return [BaseCriterion()], None
    t = root.table("criteria")
    ps, qs = _exponents(t, "p"), _exponents(t, "q")
    max_max = t.boolean("max_max", False)
    objective = t.string("objective")
    t.finish()
    if bool(ps) != bool(qs):
        raise t.error("q" if ps else "p", "p and q go together: give both lists, or neither (max-max only)")
    criteria = [Criterion(p, q) for p in ps for q in qs] + ([Criterion(None, None)] if max_max else [])
    if not criteria:
        raise t.error("p", "no criterion: give p and q lists and/or max_max = true")
    return criteria, objective


def _set_condition(name: str, t: Table) -> SetCondition:
    """``set = ["key=value", ...]`` (and a description); no key of a registered condition kind."""
    for kind in registry().condition_kinds.values():
        both = [k for k in kind.keys if k in t.data]
        if both:
            raise t.error("set", f"a condition is either a set of overrides or {'/'.join(kind.keys)}, not both "
                                 f"(here also {', '.join(both)})")
    sets = t.string_list("set")
    description = t.string("description", "")
    t.finish()
    if not sets:
        raise t.error("set", "empty: give the overrides, e.g. set = [\"constraint.crank_rotation.start=B\"]")
    for entry in sets:
        key, sep, _ = entry.partition("=")
        if not sep or not key.strip():
            raise t.error("set", f"{entry!r} is not KEY=VALUE, e.g. \"constraint.crank_rotation.start=B\"")
    return SetCondition(name, tuple(sets), description)


def _condition(name: str, t: Table):
    if not _NAME.fullmatch(name):
        raise UserError("condition names use letters, digits, '_' and '-' (they name files)", file=t.file, key=t.key)
    if "set" in t.data:
        return _set_condition(name, t)
    kinds = registry().condition_kinds
    chosen = [k for k in kinds.values() if any(key in t.data for key in k.keys)]
    if not chosen and len(kinds) == 1:      # its reader names the missing keys
        chosen = list(kinds.values())
    if len(chosen) != 1:
        known = "; ".join(f"{'/'.join(k.keys)} ({n})" for n, k in kinds.items())
        raise t.error("set", f"a condition is a set of overrides, set = [...], or the keys of one condition kind: "
                             f"{known or '(none registered)'}")
    return chosen[0].read(name, t)


def _selected(defined: dict, names: list, file, key: str) -> list:
    """The conditions named (all defined ones, in file order, when ``names`` is empty)."""
    for name in names:
        if name not in defined:
            raise UserError(f"unknown condition {name!r}{suggest(name, defined)}; the study's conditions: "
                            f"{', '.join(defined) or '(none)'}", file=file, key=key)
    if len(set(names)) != len(names):
        raise UserError(f"a condition is named twice: {', '.join(names)}", file=file, key=key)
    return [defined[n] for n in names] if names else list(defined.values())


def _check_kinds(defined: dict, file) -> None:
    """One kind of condition per study (the summary's columns follow it)."""
    kinds = list(dict.fromkeys(c.kind for c in defined.values()))
    if len(kinds) > 1:
        sets = ", ".join(n for n, c in defined.items() if c.kind == "set")
        other = next(k for k in kinds if k != "set")
        label = registry().condition_kinds[other].label if other in registry().condition_kinds else other
        raise UserError(f"mixes {label} conditions with set conditions ({sets}): use one kind per study",
                        file=file, key="conditions")


def _base_objective(problem: Path, wanted: str | None, file) -> tuple[int, dict]:
    """(index, table) of the base problem's [[objective]] that the criteria replace."""
    data, _ = read_toml(problem)
    entries = data.get("objective", [])
    entries = entries if isinstance(entries, list) else []
    names = [e.get("name", e.get("term")) if isinstance(e, dict) else None for e in entries]
    if wanted is not None:
        found = [i for i, n in enumerate(names) if n == wanted]
        what = f"named {wanted!r}"
    else:
        found = [i for i, e in enumerate(entries) if isinstance(e, dict) and e.get("term") in CRITERION_TERMS]
        what = f"with term {' or '.join(CRITERION_TERMS)}"
    if len(found) != 1:
        raise UserError(f"the base problem {problem} has {len(found)} [[objective]] entries {what} (its objectives: "
                        f"{', '.join(str(n) for n in names) or '(none)'}); the criteria replace exactly one: name it "
                        "with [criteria] objective", file=file, key="criteria.objective")
    return found[0], entries[found[0]]


def read_study(path, overrides=(), conditions=None, intervals: int | None = None) -> Study:
    """Read and check a study file. ``overrides`` (``--set``) apply to every case after the file's own
    ``[sweep] set``; ``conditions`` (``--conditions``) picks some of them; ``intervals`` sets the mesh."""
    path = Path(path)
    data, _ = read_toml(path)
    root = Table(data, path, "")
    study = root.table("study", required=True)
    name = study.string("name", path.stem)
    description = study.string("description", "")
    problem = path.parent / study.string("problem", required=True)
    study.finish()
    if not problem.is_file():
        raise study.error("problem", f"the base problem file does not exist: {problem}")
    problem = problem.resolve()

    sweep = root.table("sweep")
    workers = sweep.number("workers", 2, low=0, high=256, integer=True)
    warm_start = sweep.boolean("warm_start", True)
    time_limit = sweep.number("case_time_limit", 0, low=0)
    memory_limit = sweep.number("memory_limit", 0, low=0)
    sets = sweep.string_list("set")
    names = sweep.string_list("conditions")
    sweep.finish()
    criteria, wanted = _criteria(root)
    table = root.table("conditions", required=True)
    defined = {n: _condition(n, table.table(n)) for n in list(table.data)}
    table.finish()
    root.finish()
    if not defined:
        raise UserError("no condition: add [conditions.NAME] tables with set = [...] (or cadence and power)",
                        file=path, key="conditions")
    _check_kinds(defined, path)
    chosen = _selected(defined, names, path, "sweep.conditions")
    if conditions:
        chosen = _selected(defined, list(conditions), path, "--conditions")
    if intervals is not None:
        if intervals < 2:
            raise UserError(f"must be >= 2, got {intervals}", key="--intervals")
        sets = [*sets, f"transcription.intervals={intervals}"]
    kind = registry().condition_kinds.get(chosen[0].kind)
    if kind is not None and kind.check_base is not None:
        kind.check_base(problem, path)
    index, base = (None, {}) if isinstance(criteria[0], BaseCriterion) else _base_objective(problem, wanted, path)
    return Study(path, name, description, problem, chosen, criteria, [*sets, *overrides], index, base,
                 workers, warm_start, time_limit or None, memory_limit or None)


def make_cases(study: Study) -> list:
    """Every case, conditions in order, each condition's criteria in file order; every problem is loaded
    and checked here, so a bad one stops the sweep before anything runs."""
    cases = []
    for condition in study.conditions:
        for criterion in study.criteria:
            name = f"{condition.name}_{criterion.name}"
            sets = [*condition.overrides(), *criterion.overrides(study.objective_index, study.base_objective),
                    *study.overrides]
            try:
                spec = load_problem(study.problem, overrides=sets)
            except UserError as exc:
                raise _case_error(study, condition, name, exc) from None
            cases.append(Case(name, condition, criterion, spec, text_sha256(spec.text)))
    return cases


def _case_error(study: Study, condition, name: str, exc: UserError) -> UserError:
    """A case's problem did not load: blamed on the condition's ``set`` entry when one of them caused it."""
    for entry in getattr(condition, "sets", ()):
        if exc.detail.endswith(f"(set by --set {entry})") or exc.key == f"--set {entry}":
            detail = exc.detail.removesuffix(f" (set by --set {entry})")
            return UserError(f"{entry!r}: [{exc.key}] {detail} (in the base problem {study.problem})",
                             file=study.path, key=f"conditions.{condition.name}.set")
    return UserError(f"case {name}: {exc.detail}", file=exc.file, key=exc.key)


def chain_order(criteria: list) -> list:
    """The order in which one condition's cases warm-start each other: p ascending, q snaking (up for the
    first p, down for the next, ...) so each step changes one exponent by one; max-max last, after the
    largest p (whose criterion is nearest to a max)."""
    ps = sorted({c.p for c in criteria if c.p is not None})
    order = []
    for i, p in enumerate(ps):
        row = sorted((c for c in criteria if c.p == p), key=lambda c: c.q)
        order += row if i % 2 == 0 else row[::-1]
    return order + [c for c in criteria if c.p is None]
