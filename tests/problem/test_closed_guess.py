"""Starting guesses that do not depend on luck (issue 26 item 3): the closed-loop guess closes at every node
whatever the step between nodes, the duration follows from the cadence, and a warm start whose guess cannot
be closed falls back before the solve gives up."""

from dataclasses import replace

import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.problem import dependent
from iid_pin.problem.spec import load_problem
from iid_pin.solve import driver

L1, L2 = 0.45, 0.42       # thigh, shank (m)


class Reach:
    """A planar two-link leg (hip at the origin, joints 1 and 2) whose end holds a point on a circle of
    radius r about (cx, cz), at the angle of coordinate 0 (a crank): phi = end - pedal (2 rows)."""

    def __init__(self, r=0.17, cx=0.0, cz=-0.65):
        self.r, self.cx, self.cz = r, cx, cz

    def _end(self, q):
        return np.array([L1 * np.sin(q[1]) + L2 * np.sin(q[1] + q[2]), -L1 * np.cos(q[1]) - L2 * np.cos(q[1] + q[2])])

    def position(self, q):
        pedal = np.array([self.cx + self.r * np.sin(q[0]), self.cz + self.r * np.cos(q[0])])
        return (self._end(q) - pedal).reshape(2, 1)

    def jacobian(self, q):
        a, b = q[1], q[1] + q[2]
        J = np.zeros((2, 3))
        J[:, 0] = [-self.r * np.cos(q[0]), self.r * np.sin(q[0])]
        J[:, 1] = [L1 * np.cos(a) + L2 * np.cos(b), L1 * np.sin(a) + L2 * np.sin(b)]
        J[:, 2] = [L2 * np.cos(b), L2 * np.sin(b)]
        return J

    def drift(self, q, v):
        eps = 1e-7
        dJ = sum((self.jacobian(q + eps * v[i] * np.eye(3)[i]) - self.jacobian(q)) / eps for i in range(3))
        return (dJ @ v).reshape(2, 1)


LOWER, UPPER = np.array([-0.5, -2.6]), np.array([2.5, -0.01])   # hip; knee flexed only


def crank_guess(K, turns=1.0, start=(0.9, -1.0)):
    """Crank angle over ``turns`` revolutions in K points; the legs all at one posture (the file's)."""
    Q = np.zeros((3, K))
    Q[0] = np.linspace(0.0, 2 * np.pi * turns, K)
    Q[1], Q[2] = start
    return Q, np.zeros_like(Q), np.zeros_like(Q)


@pytest.mark.parametrize("K", [3, 5, 9, 41])
def test_the_guess_closes_at_every_node_even_with_large_steps(K):
    """One revolution in K points (K = 3: 180 deg between nodes): every node closes, all on one branch."""
    loop = Reach()
    Q, V, A = crank_guess(K)
    q, v, a = dependent.consistent_guess([loop], [1, 2], Q, V, A, LOWER, UPPER)
    for k in range(K):
        x = Q[:, k].copy()
        x[[1, 2]] = q[:, k]
        assert np.abs(loop.position(x)).max() < 1e-10, k
    assert (q[1] < 0).all()                              # knee flexed throughout: the same branch


def _closed(loop, x, seed):
    """x with joints 1, 2 closed by Newton from ``seed`` (the branch of the seed)."""
    x = np.array(x, float)
    x[[1, 2]] = seed
    for _ in range(60):
        x[[1, 2]] -= np.linalg.lstsq(loop.jacobian(x)[:, 1:], loop.position(x).ravel(), rcond=None)[0]
    assert np.abs(loop.position(x)).max() < 1e-12
    return x[[1, 2]]


def test_a_node_closes_from_its_own_guess_when_the_neighbour_is_stuck_at_a_limit():
    """Node 0 (pedal at the bottom, the leg nearly straight) is closed with the knee slightly hyperextended;
    node 1 (pedal to the side) cannot be reached on that branch within the knee's limit (0.3 rad), only
    flexed, as its own guess (e.g. a coarse solution resampled) has it."""
    loop = Reach(r=0.2, cz=-0.666)
    lower, upper = np.array([-1.5, -2.6]), np.array([2.5, 0.3])
    Q = np.zeros((3, 2))
    Q[0] = [np.pi, np.pi / 2]
    Q[1:, 0] = _closed(loop, Q[:, 0], [-0.1, 0.2])
    Q[1:, 1] = _closed(loop, Q[:, 1], [0.3, -1.2])
    assert Q[2, 0] > 0 and Q[2, 1] < -1.0
    q, *_ = dependent.consistent_guess([loop], [1, 2], Q, np.zeros_like(Q), np.zeros_like(Q), lower, upper)
    for k in range(2):
        x = Q[:, k].copy()
        x[[1, 2]] = q[:, k]
        assert np.abs(loop.position(x)).max() < 1e-10, k


def test_a_guess_that_cannot_close_says_so_without_blaming_the_posture():
    """Out of reach at some node: LoopsNotClosed (a UserError) naming the node; from a resampled solution
    (source = "guess") it does not point at initial.posture_deg."""
    loop = Reach(r=0.3, cz=-0.8)          # the pedal's far point is beyond L1 + L2
    Q, V, A = crank_guess(9)
    with pytest.raises(dependent.LoopsNotClosed) as info:
        dependent.consistent_guess([loop], [1, 2], Q, V, A, LOWER, UPPER, source="guess")
    assert isinstance(info.value, UserError) and "initial.posture_deg" not in str(info.value)
    assert "/8" in str(info.value) and info.value.key is None
    with pytest.raises(dependent.LoopsNotClosed) as info:
        dependent.consistent_guess([loop], [1, 2], Q, V, A, LOWER, UPPER, file="p.toml")
    assert info.value.key == "initial.posture_deg"


# ---------------------------------------------------------------- the duration of one revolution
PEDALING = "problems/pedaling.toml"


@pytest.mark.parametrize("cadence", [20.0, 30.0, 60.0, 150.0, 200.0])
def test_the_duration_follows_from_the_cadence(cadence):
    spec = load_problem(PEDALING, overrides=[f"parameters.cadence.value={cadence}"])
    derived = driver.revolution_duration(spec)
    T = 60.0 / cadence
    assert derived.duration_min < T < derived.duration_max
    assert derived.duration_guess == pytest.approx(T)


def test_the_bundled_duration_is_kept():
    spec = load_problem(PEDALING)
    derived = driver.revolution_duration(spec)
    assert (derived.duration_guess, derived.duration_min, derived.duration_max) == (0.6336, 0.3, 1.5)


# ---------------------------------------------------------------- fallbacks of the warm start
def test_a_warm_start_that_cannot_close_falls_back_to_other_meshes_then_cold(monkeypatch):
    """The fine build from the coarse guess fails to close: another coarse mesh, then the cold guess."""
    spec = load_problem(PEDALING, intervals=40, overrides=["solver.compile=false"])
    tried, builds = [], []

    class Prepared:
        def __init__(self, built, stop=None):
            self.built = built

        def solve(self, warm_start=None, out=None, parameters=None):
            return replace(FAKE, solve=replace(FAKE.solve, converged=True, status="Solve_Succeeded"))

    def coarse_guess(spec, out=None, stop=None, factor=driver.COARSE_FACTOR):
        tried.append(factor)
        return replace(FAKE, solve=replace(FAKE.solve, converged=True, iterations=3)), f"guess from {factor}"

    def build(spec, guess=None):
        builds.append(guess)
        if guess is not None:
            raise dependent.LoopsNotClosed("the loops do not close at t = 2/80 of the resampled guess")
        return "cold build"

    monkeypatch.setattr(driver, "coarse_guess", coarse_guess)
    monkeypatch.setattr(driver, "build_problem", build)
    monkeypatch.setattr(driver, "PreparedProblem", Prepared)
    result, prepared = driver.solve_problem(spec)
    assert prepared.built == "cold build" and builds[-1] is None and len(tried) >= 2
    assert result.converged


from tests.cli.test_failures import fake_result  # noqa: E402

FAKE = fake_result()
