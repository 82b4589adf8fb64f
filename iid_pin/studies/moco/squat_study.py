"""Moco's predictive squat-to-stand (exampleSquatToStand's muscle-driven model and bounds) as a MocoStudy.

Runs only where ``opensim`` imports, in a process without ``casadi`` (the opensim wheel bundles its own).
Settings, from Moco's exampleSquatToStand (OpenSim 4.6, ``getMuscleDrivenModel`` and the predictive
problem's bounds): the model's Millard muscles replaced by DeGrooteFregly2016Muscle (which keeps their
time constants, fibre damping and passive strain), minimum control 0, max isometric force doubled,
active_force_width_scale 1.5, soleus without passive fibre force; rigid tendons (the example's helper of
4.6 makes them compliant; the benchmark uses rigid ones, as iid_pin's squat_to_stand problem does);
activation dynamics on or off (off: the controls are the activations). Time [0, 1] s; hip [-2, 0.5],
knee [-2, 0], ankle [-0.5, 0.7] rad from (-2, -2, -0.5) to (0, 0, 0); every speed 0 at both ends;
MocoControlGoal (integral of the sum of squared controls, weight 1); CasADi solver, Hermite-Simpson,
convergence and constraint tolerance 1e-4, everything else Moco's default.
"""

from __future__ import annotations

COORDINATES = (  # (state path, trajectory bounds, initial value, final value)
    ("/jointset/hip_r/hip_flexion_r/value", (-2.0, 0.5), -2.0, 0.0),
    ("/jointset/knee_r/knee_angle_r/value", (-2.0, 0.0), -2.0, 0.0),
    ("/jointset/ankle_r/ankle_angle_r/value", (-0.5, 0.7), -0.5, 0.0),
)


def muscle_driven_model(osim_path: str, activation_dynamics: bool):
    """The example's muscle-driven model (see the module docstring), not yet initialized."""
    import opensim as osim

    model = osim.Model(osim_path)
    model.finalizeConnections()
    osim.DeGrooteFregly2016Muscle.replaceMuscles(model)
    muscles = model.updMuscles()
    for i in range(muscles.getSize()):
        muscle = muscles.get(i)
        muscle.setMinControl(0.0)
        muscle.set_ignore_activation_dynamics(not activation_dynamics)
        muscle.set_ignore_tendon_compliance(True)
        muscle.set_max_isometric_force(2.0 * muscle.get_max_isometric_force())
        dgf = osim.DeGrooteFregly2016Muscle.safeDownCast(muscle)
        dgf.set_active_force_width_scale(1.5)
        if muscle.getName() == "soleus_r":
            dgf.set_ignore_passive_fiber_force(True)
    model.finalizeConnections()
    return model


def squat_study(model, mesh_intervals: int = 50, threads: int = 2, tolerance: float = 1e-4):
    """(MocoStudy, MocoCasADiSolver) of the predictive squat-to-stand on `model`."""
    import opensim as osim

    study = osim.MocoStudy()
    study.setName("squat_to_stand")
    problem = study.updProblem()
    problem.setModel(model)
    problem.setTimeBounds(0, 1)
    for path, bounds, start, end in COORDINATES:
        problem.setStateInfo(path, list(bounds), start, end)
    problem.setStateInfoPattern("/jointset/.*/speed", [], 0, 0)
    problem.addGoal(osim.MocoControlGoal("effort"))
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(mesh_intervals)
    solver.set_transcription_scheme("hermite-simpson")
    solver.set_optim_convergence_tolerance(tolerance)
    solver.set_optim_constraint_tolerance(tolerance)
    solver.set_parallel(threads)
    return study, solver
