"""Solve a problem spec and turn the solution into a Result."""

from dataclasses import replace

import numpy as np

from iid_pin.problem.build import BuiltProblem, build_problem
from iid_pin.problem.spec import ProblemSpec
from iid_pin.result import Result, file_sha256, units_from_model
from iid_pin.solvers.ipopt import SolveOutcome, solve_nlp
from iid_pin.tasks.jump import jump_summary

FIXED_OUTPUTS = ("com", "com_velocity", "tau_muscle", "tau_contact", "tau_reserve")


def worst_violations(built: BuiltProblem, g: np.ndarray, count: int = 5, tol: float = 1e-6) -> dict:
    """The ``count`` most violated constraints by label, with the amount (in scaled units)."""
    viol = np.maximum(np.maximum(built.lbg - g, g - built.ubg), 0.0)
    order = np.argsort(-viol)[:count]
    return {built.g_labels[i]: float(viol[i]) for i in order if viol[i] > tol}


def _per_node(values: np.ndarray, shape: tuple) -> np.ndarray:
    """(rows, K) column-major flattened point values -> (K, *shape)."""
    K = values.shape[1]
    if not shape:
        return values.reshape(K)
    return values.T.reshape((K,) + tuple(reversed(shape))).transpose([0] + list(range(len(shape), 0, -1)))


def _muscle_fields(built, out) -> dict:
    muscles = [e for e in built.elements if e.kind == "muscle"]
    if not muscles or not muscles[0].names:
        return {}
    m = muscles[0]
    meta = built.output_meta
    return {"muscle_names": m.names,
            **{field: _per_node(out[f"{m.name}_{key}"], meta[f"{m.name}_{key}"].shape)
               for field, key in (("muscle_force", "force"), ("muscle_strength", "strength"),
                                  ("muscle_length", "length"), ("muscle_moment_arm", "moment_arm"))}}


def _contact_fields(built, out) -> dict:
    contacts = [e for e in built.elements if e.kind == "contact" and f"{e.name}_force" in out]
    if not contacts:
        return {}
    forces = np.stack([out[f"{c.name}_force"].T for c in contacts], axis=1)
    moments = np.stack([out[f"{c.name}_moment"].T for c in contacts], axis=1)
    origins = np.stack([out[f"{c.name}_origin"].T for c in contacts], axis=1)
    fz = forces[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(fz > 1e-3 * built.body_weight, -moments[:, :, 1] / fz, np.nan)
    cop = origins.copy()
    cop[:, :, 0] += dx
    cop[np.isnan(dx)] = np.nan
    return {"contact_names": [c.name for c in contacts], "contact_force": forces, "contact_moment": moments,
            "contact_cop": cop}


def _declared_outputs(built, out) -> dict:
    """Every element output that has no fixed Result field, by name with unit, dims and labels."""
    fields = {"outputs": {}, "output_units": {}, "output_dims": {}, "output_labels": {}, "output_descriptions": {}}
    for name, meta in built.output_meta.items():
        if name in FIXED_OUTPUTS or name.startswith("cost_"):
            continue
        fields["outputs"][name] = _per_node(out[name], meta.shape)
        fields["output_units"][name] = meta.unit
        fields["output_dims"][name] = ["node", *meta.dims]
        if meta.labels and meta.shape:
            fields["output_labels"][name] = list(meta.labels)
        fields["output_descriptions"][name] = meta.description
    return fields


def result_from_solution(built: BuiltProblem, outcome: SolveOutcome) -> Result:
    """Evaluate every exported quantity at the solution (or last iterate)."""
    out = {k: np.array(v) for k, v in built.extract.call({"x": outcome.x}).items()}
    terms = np.array(built.objective_terms(outcome.x)).ravel()
    gravity = np.array(built.human.pin_model.gravity.linear).ravel()
    joint_units, q_units = units_from_model(built.human.pin_model)
    spec = built.spec
    result = Result(
        time=out["time"].ravel(), joint_names=built.joint_names, joint_units=joint_units, q_units=q_units,
        q=out["q"].T, v=out["v"].T, a=out["a"].T,
        tau_muscle=out["tau_muscle"].T, tau_contact=out["tau_contact"].T, tau_reserve=out["tau_reserve"].T,
        com_position=out["com"].T, com_velocity=out["com_velocity"].T, objective=outcome.objective,
        **_muscle_fields(built, out), **_contact_fields(built, out), **_declared_outputs(built, out),
        parameters={n: float(outcome.x[i]) for n, i in built.parameter_index.items()},
        parameter_units={p.name: p.unit for p in spec.parameters},
        parameter_free={p.name: p.free for p in spec.parameters},
        reports=list(spec.reports),
        objective_terms=dict(zip(built.term_names, terms.tolist())),
        constraint_violations=worst_violations(built, outcome.g),
        solver="ipopt", status=outcome.status, converged=outcome.success, iterations=outcome.iterations,
        wall_time=outcome.wall_time, transcription=spec.method, n_intervals=spec.intervals,
        problem_text=spec.text, problem_path=str(spec.path), model_path=str(spec.urdf),
        model_sha256=file_sha256(spec.urdf), subject=spec.subject, gravity=gravity,
    )
    summary, units = {}, {}
    if "jump" in spec.reports:
        summary, units = jump_summary(result, built.body_weight, float(built.standing_com[2]))
    summary["objective"] = float(outcome.objective)
    units["objective"] = "1"
    return replace(result, summary=summary, summary_units=units)


COARSE_FACTOR = 6      # the warm-start mesh has N/6 intervals
MIN_WARM_START = 24    # meshes finer than this are warm-started from a coarse solve


def coarse_guess(spec: ProblemSpec, out=None):
    """Solve the same problem on a coarse collocation mesh, as the initial guess for the fine one
    (mesh continuation). Returns (result, built, outcome) of the coarse solve, or Nones when the mesh is
    too small to be worth it; the result is not converged when the coarse solve failed or was stopped."""
    if spec.intervals < MIN_WARM_START:
        return None, None, None
    # B-spline problems start from a coarse Hermite–Simpson solve (their control points are fitted to it)
    method = "hermite_simpson" if spec.method == "bspline" else spec.method
    coarse = replace(spec, intervals=max(8, spec.intervals // COARSE_FACTOR), method=method)
    built = build_problem(coarse)
    outcome = solve_nlp(built.nlp, built.x0, built.lbx, built.ubx, built.lbg, built.ubg, coarse.solver,
                        progress_every=10**9, out=None, derivatives=built.nlp_options)
    if out is not None:
        print(f"warm start: {coarse.intervals} intervals, {outcome.iterations} iterations, "
              f"{outcome.wall_time:.1f} s, {outcome.status}", file=out, flush=True)
    return result_from_solution(built, outcome), built, outcome


def solve_problem(spec: ProblemSpec, out=None, warm_start: bool = True) -> tuple[Result, BuiltProblem]:
    """Build, solve and read back one problem; the Result says whether it converged.

    With ``warm_start`` a fine collocation mesh starts from the solution on a mesh six times coarser;
    the reported wall time and iterations include both solves."""
    coarse, coarse_built, coarse_outcome = coarse_guess(spec, out) if warm_start else (None, None, None)
    if coarse is not None and coarse.status == "Interrupted_By_User":
        return coarse, coarse_built           # Ctrl-C during the warm start: keep what we have
    guess = coarse_built.guess_at(coarse_outcome.x) if coarse is not None and coarse.converged else None
    built = build_problem(spec, guess=guess)
    if out is not None:
        n_x, n_g = built.nlp["x"].shape[0], built.nlp["g"].shape[0]
        print(f"{spec.name}: {spec.method}, {spec.intervals} intervals, {n_x} variables, "
              f"{n_g} constraints", file=out, flush=True)
    outcome = solve_nlp(built.nlp, built.x0, built.lbx, built.ubx, built.lbg, built.ubg, spec.solver,
                        progress_every=spec.solver.get("print_every", 10), out=out, warm=guess is not None,
                        derivatives=built.nlp_options)
    if guess is not None:
        outcome = replace(outcome, iterations=outcome.iterations + coarse.iterations,
                          wall_time=outcome.wall_time + coarse.wall_time)
    return result_from_solution(built, outcome), built
