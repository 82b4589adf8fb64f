"""Figures of a Result: each plot shows the Result's numbers (in the labelled units) and plot_all writes PNGs."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from iid_pin.result import Contacts, Forces, Motion, Muscles, Result, Solve
from iid_pin.viz import plots

MUSCLES = ["glut_max", "vasti", "soleus"]


def synthetic_result(n: int = 40, muscles: bool = True, contacts: bool = True) -> Result:
    """A squat-jump-like Result without a model: 1 translation + 3 angles, 3 muscles, one foot contact."""
    t = np.linspace(0.0, 0.6, n)
    s = t / t[-1]
    names = ["root_z", "ankle_angle", "knee_angle", "hip_flexion"]
    q = np.stack([0.02 * s, 0.5 * (1 - s), -1.5 * (1 - s), 1.2 * (1 - s)], axis=1)
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    com = np.stack([0.05 * s, 0 * s, 0.6 + 0.4 * s ** 2], axis=1)
    vcom = np.gradient(com, t, axis=0)
    zeros = np.zeros((n, 4))
    muscle_record, contact_record = Muscles(), Contacts()
    if muscles:
        strength = np.tile([3000.0, 9000.0, 6000.0], (n, 1))
        muscle_record = Muscles(names=MUSCLES, force=strength * np.stack([s, s ** 2, 1 - s], axis=1),
                                strength=strength, length=np.full((n, 3), 0.3), moment_arm=np.zeros((n, 3, 4)))
    if contacts:
        force = np.zeros((n, 1, 3))
        force[:, 0, 2] = 600.0 * (1 + np.sin(np.pi * s))
        force[:, 0, 0] = 40.0 * s
        cop = np.zeros((n, 1, 3))
        cop[:, 0, 0] = 0.03 + 0.1 * s
        cop[-1] = np.nan
        contact_record = Contacts(names=["foot"], force=force, moment=np.zeros((n, 1, 3)), cop=cop)
    return Result(motion=Motion(time=t, joint_names=names, joint_units=["m", "rad", "rad", "rad"], q=q, v=v, a=a,
                                com_position=com, com_velocity=vcom),
                  forces=Forces(tau_muscle=zeros, tau_contact=zeros, tau_reserve=zeros, muscles=muscle_record,
                                contacts=contact_record),
                  solve=Solve(objective=-0.45, objective_terms={"jump_height": -0.5, "reserve_effort": 0.05})
                  ).validate()


@pytest.fixture(scope="module")
def result():
    return synthetic_result()


def test_joint_angles_in_degrees_translations_in_metres(result):
    fig = plots.plot_joint_angles(result)
    angle_ax, length_ax = fig.axes[:2]
    assert "deg" in angle_ax.get_ylabel() and "(m)" in length_ax.get_ylabel()
    lines = {line.get_label(): line for line in angle_ax.get_lines()}
    assert set(lines) == {"ankle_angle", "knee_angle", "hip_flexion"}
    np.testing.assert_allclose(lines["knee_angle"].get_ydata(), np.degrees(result.motion.q[:, 2]))
    np.testing.assert_allclose(length_ax.get_lines()[0].get_ydata(), result.motion.q[:, 0])
    assert "time (s)" == length_ax.get_xlabel()


def test_com_height_and_vertical_velocity(result):
    fig = plots.plot_com(result)
    height, velocity = fig.axes[:2]
    np.testing.assert_allclose(height.get_lines()[0].get_ydata(), result.motion.com_position[:, 2])
    np.testing.assert_allclose(velocity.get_lines()[0].get_ydata(), result.motion.com_velocity[:, 2])
    assert "(m)" in height.get_ylabel() and "(m/s)" in velocity.get_ylabel()
    # overlay a second result on the same axes (how validation plots reuse the functions)
    plots.plot_com(synthetic_result(n=20), fig=fig, label="coarse")
    assert len(fig.axes[0].get_lines()) == 2


def test_grf_components_and_cop(result):
    fig = plots.plot_grf(result)
    forces, cop = fig.axes[:2]
    lines = {line.get_label(): line for line in forces.get_lines() if not line.get_label().startswith("_")}
    assert set(lines) == {"foot Fx", "foot Fz"}  # Fy is identically zero: left out
    np.testing.assert_allclose(lines["foot Fz"].get_ydata(), result.forces.contacts.force[:, 0, 2])
    cop_x = [line for line in cop.get_lines() if line.get_label() == "foot COP x"][0]
    np.testing.assert_allclose(cop_x.get_ydata(), result.forces.contacts.cop[:, 0, 0])  # NaN where no contact
    assert "(N)" in forces.get_ylabel() and "(m)" in cop.get_ylabel()


def test_muscle_heat_map_shows_f_over_n_with_names(result):
    fig = plots.plot_muscles(result)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == MUSCLES
    mesh = ax.collections[0]
    expected = (result.forces.muscles.force / result.forces.muscles.strength).T
    np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(expected.shape), expected)
    assert mesh.get_clim() == (0.0, 1.0)
    assert any("f/N" in a.get_ylabel() for a in fig.axes[1:])  # colour bar label


def test_objective_terms_bars(result):
    fig = plots.plot_objective_terms(result)
    ax = fig.axes[0]
    widths = [bar.get_width() for bar in ax.patches]
    assert widths == pytest.approx(list(result.solve.objective_terms.values()))
    assert [t.get_text() for t in ax.get_yticklabels()] == list(result.solve.objective_terms)


def test_functions_return_figures_even_without_data():
    bare = synthetic_result(muscles=False, contacts=False)
    for make in (plots.plot_joint_angles, plots.plot_com, plots.plot_grf, plots.plot_muscles,
                 plots.plot_objective_terms, plots.plot_chatter):
        assert isinstance(make(bare), Figure)


@pytest.mark.slow
def test_plot_all_writes_nontrivial_pngs(result, tmp_path):
    lines = []
    written = plots.plot_all(result, tmp_path / "figs", progress=lines.append)
    names = sorted(p.name for p in written)
    assert names == ["chatter.png", "com.png", "grf.png", "joint_angles.png", "muscles.png", "objective.png"]
    assert len(lines) == len(plots.figures()) and sum("wrote" in line for line in lines) == 6
    assert sum("skipped pedaling.png" in line for line in lines) == 1     # a jump has no crank
    for path in written:
        assert path.stat().st_size > 10_000
        image = imread(path)
        assert image.shape[0] > 200 and image.shape[1] > 500
        assert image[..., :3].std() > 0.05  # not a blank canvas
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == names  # no temporary files left


@pytest.mark.slow
def test_plot_all_skips_figures_without_data(tmp_path):
    lines = []
    written = plots.plot_all(synthetic_result(muscles=False, contacts=False), tmp_path, progress=lines.append)
    assert sorted(p.name for p in written) == ["com.png", "joint_angles.png", "objective.png"]
    assert sum("skipped" in line for line in lines) == 7   # grf, muscles, chatter, clearance, pedaling, activity_revolution, crank
    assert not Path(tmp_path / "muscles.png").exists()
    assert not Path(tmp_path / "chatter.png").exists()
