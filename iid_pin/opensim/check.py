"""An imported URDF's muscle lengths and moment arms against OpenSim's own on the .osim it came from.

Per muscle, over the grid of the coordinates it crosses (iid_pin.opensim.paths.muscle_sampling: each
coordinate over its range, the others at their default): RMS and max length error, and per coordinate the
RMS moment-arm error next to OpenSim's RMS moment arm. Moment arms on both sides are r = -dL/dq by central
differences of the lengths (dependent coordinates following their coupler, and on our side the URDF's
coupled joints following theirs: the total derivative), so the two are computed the same way. OpenSim runs in a subprocess (iid_pin.opensim.oracle).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.couplers import complete_posture
from iid_pin.opensim.reader import OsimModel, parse_osim
from iid_pin.opensim.joints import dependent_coordinates
from iid_pin.opensim.kinematics import complete_values
from iid_pin.opensim.paths import fixed_path_lengths, muscle_sampling, urdf_link_poses

SIGNIFICANT = 5e-3   # m: moment arms below this are not checked for sign


@dataclass(frozen=True)
class MuscleError:
    """Errors of one muscle (m): ``moment_arm_rms[k]`` and ``moment_arm_reference[k]`` (OpenSim's RMS moment arm)
    for ``coordinates[k]``; ``sign_errors[k]``: grid postures where OpenSim's moment arm exceeds SIGNIFICANT and
    ours has the other sign."""

    name: str
    coordinates: tuple
    postures: int
    length_rms: float
    length_max: float
    moment_arm_rms: tuple
    moment_arm_reference: tuple
    sign_errors: tuple = ()


def opensim_available() -> bool:
    return importlib.util.find_spec("opensim") is not None


def opensim_lengths(osim_path: str, coordinates: list, postures: list, muscles: list, timeout: float = 600.0) -> dict:
    """OpenSim's lengths (postures, muscles) and version, from the oracle subprocess; UserError if it fails."""
    request = {"model": str(Path(osim_path).resolve()), "coordinates": coordinates, "postures": postures,
               "muscles": muscles}
    package_root = str(Path(__file__).resolve().parents[2])      # iid_pin importable however we were started
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p)}
    try:
        proc = subprocess.run([sys.executable, "-m", "iid_pin.opensim.oracle"], input=json.dumps(request),
                              capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        raise UserError(f"OpenSim did not answer within {timeout:.0f} s", file=osim_path) from None
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise UserError(f"OpenSim failed: {proc.stderr.strip()[-500:]}", file=osim_path)
    out = json.loads(lines[-1])
    return {"lengths": np.array(out["lengths"], dtype=float), "version": out["version"]}


def union_postures(samplings: dict) -> tuple[list, dict]:
    """(the distinct postures of several Samplings, {muscle: their rows for its postures()})."""
    index, postures = {}, []
    for s in samplings.values():
        for p in s.postures():
            key = tuple(sorted(p.items()))
            if key not in index:
                index[key] = len(postures)
                postures.append(p)
    return postures, {name: [index[tuple(sorted(p.items()))] for p in s.postures()] for name, s in samplings.items()}


def sampled_opensim_lengths(model: OsimModel, samplings: dict, timeout: float = 600.0) -> tuple[dict, str]:
    """({muscle: OpenSim's lengths at its Sampling's postures()}, OpenSim's version), one subprocess for all."""
    postures, rows = union_postures(samplings)
    names = list(complete_values(model))
    full = [complete_values(model, p) for p in postures]
    out = opensim_lengths(model.path, names, [[v[n] for n in names] for v in full], list(samplings), timeout)
    return {name: out["lengths"][rows[name], k] for k, name in enumerate(samplings)}, out["version"]


def _our_lengths(model: OsimModel, urdf_path: str | Path) -> tuple[dict, dict]:
    """({muscle: its Sampling}, {muscle: the URDF's lengths at the Sampling's postures()}) of the URDF's muscles
    that the .osim has."""
    from iid_pin.model.loading import load_human

    dependent = dependent_coordinates(model)
    human = load_human(urdf_path)
    muscles = [m for m in human.muscles if m.name in model.muscles]
    samplings = {m.name: muscle_sampling(model, model.muscles[m.name], dependent) for m in muscles}
    postures, rows = union_postures(samplings)
    poses = urdf_link_poses(human.pin_model, [complete_posture(p, human.couplers) for p in postures])
    lengths = {m.name: fixed_path_lengths([p.link for p in m.points], np.array([p.position for p in m.points]),
                                          {link: poses[link][rows[m.name]] for link in {p.link for p in m.points}})
               for m in muscles}
    return samplings, lengths


def sampled_urdf_lengths(osim_path: str | Path, urdf_path: str | Path) -> dict:
    """{muscle: the URDF's lengths (m) at its muscle_sampling postures (lengths, then the differences' steps)}
    for the URDF's muscles that the .osim has (no OpenSim needed): two fits of one path compared by what they
    give, not by their points (a fit's points may move along a direction that leaves the lengths unchanged)."""
    return _our_lengths(parse_osim(osim_path), urdf_path)[1]


def fresh_import_differences(imported, urdf_path: str | Path, muscles: bool = True, length_tol: float = 5e-5) -> list[str]:
    """Where the bundled ``urdf_path`` differs from a fresh import ``imported`` (an ImportedModel) of its .osim:
    by value (iid_pin.model.urdf_compare, numbers within 1e-9, comments not compared), the muscle points by
    the lengths they give at the fit postures, within ``length_tol`` m (a wrap fit's points can move along
    directions that leave its lengths unchanged, so a rebuild on another CPU may move them by millimetres).
    ``muscles`` False: the muscles are not compared (no OpenSim to fit the wraps)."""
    import tempfile

    from iid_pin.model.urdf_compare import urdf_differences
    from iid_pin.opensim.importer import urdf_text

    urdf_path = Path(urdf_path)
    out = urdf_differences(urdf_text(imported, urdf_path), urdf_path.read_text(), abs_=1e-9, comments=False,
                           skip=("point",) if muscles else ("muscles",))
    if muscles and not out:
        with tempfile.TemporaryDirectory() as tmp:
            fresh = Path(tmp) / urdf_path.name
            fresh.write_text(urdf_text(imported, fresh))
            ours, bundled = (sampled_urdf_lengths(imported.source, u) for u in (fresh, urdf_path))
        out += [f"muscle {m}: lengths differ by {np.abs(ours[m] - bundled[m]).max():.3g} m" for m in ours
                if np.abs(ours[m] - bundled[m]).max() > length_tol]
    return out


def compare_with_opensim(osim_path: str | Path, urdf_path: str | Path, timeout: float = 600.0) -> tuple[list, str]:
    """([MuscleError per URDF muscle that the .osim has], OpenSim's version)."""
    model = parse_osim(osim_path)
    samplings, ours = _our_lengths(model, urdf_path)
    theirs, version = sampled_opensim_lengths(model, samplings, timeout)
    errors = []
    for name, s in samplings.items():
        ours_l, ours_r = s.split(ours[name])
        ref_l, ref_r = s.split(theirs[name])
        d = ours_l - ref_l
        errors.append(MuscleError(
            name, s.coordinates, len(s.base), float(np.sqrt(np.mean(d**2))), float(np.abs(d).max()),
            tuple(float(np.sqrt(np.mean((ours_r[:, j] - ref_r[:, j]) ** 2))) for j in range(len(s.coordinates))),
            tuple(float(np.sqrt(np.mean(ref_r[:, j] ** 2))) for j in range(len(s.coordinates))),
            tuple(int(np.sum((np.abs(ref_r[:, j]) > SIGNIFICANT) & (np.sign(ours_r[:, j]) != np.sign(ref_r[:, j]))))
                  for j in range(len(s.coordinates)))))
    return errors, version


def error_lines(errors: list) -> list[str]:
    """A table, mm: length RMS / max, then per coordinate RMS moment-arm error / OpenSim's RMS moment arm (and
    how many postures have the other sign where OpenSim's exceeds 5 mm, if any)."""
    width = max([len(e.name) for e in errors] + [6])
    out = [f"{'muscle':<{width}}  postures  length rms/max mm  moment arms: coordinate rms error / rms OpenSim (mm)"]
    for e in errors:
        arms = "; ".join(f"{c} {1000 * r:.2f} / {1000 * ref:.2f}" + (f" ({_signs(n)})" if n else "")
                         for c, r, ref, n in zip(e.coordinates, e.moment_arm_rms, e.moment_arm_reference, e.sign_errors))
        out.append(f"{e.name:<{width}}  {e.postures:8d}  {1000 * e.length_rms:7.2f} / {1000 * e.length_max:6.2f}  {arms}")
    return out


def _signs(n: int) -> str:
    return f"{n} sign{'s differ' if n > 1 else ' differs'}"
