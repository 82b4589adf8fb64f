"""Box's Complex method on classic constrained problems with known optima, and its contract: seeded,
within budget and bounds, batched starting vertices, strict options."""

import math
import re
import threading
import time

import numpy as np
import pytest

from iid_pin.nlp.complex import INSIDE, ComplexOptions, minimize

S3 = math.sqrt(3.0)


def box_1965(x):
    """Box's own problem, maximize [9 - (x1 - 3)^2] x2^3 / (27 sqrt 3), as a minimization."""
    x1, x2 = x
    if x2 > x1 / S3 or x1 + S3 * x2 > 6.0:
        return None                                    # implicit constraints
    return -(9.0 - (x1 - 3.0) ** 2) * x2**3 / (27.0 * S3)


def post_office(x):
    """Rosenbrock's post-office parcel problem, maximize x1 x2 x3 with 0 <= x1 + 2 x2 + 2 x3 <= 72."""
    girth = x[0] + 2.0 * x[1] + 2.0 * x[2]
    return None if not 0.0 <= girth <= 72.0 else -x[0] * x[1] * x[2]


def rosen_suzuki(x):
    """Rosen and Suzuki (1965): a convex quadratic under three quadratic constraints (Hock-Schittkowski 43)."""
    x1, x2, x3, x4 = x
    g = (x1**2 + x2**2 + x3**2 + x4**2 + x1 - x2 + x3 - x4 - 8.0,
         x1**2 + 2 * x2**2 + x3**2 + 2 * x4**2 - x1 - x4 - 10.0,
         2 * x1**2 + x2**2 + x3**2 + 2 * x1 - x2 - x4 - 5.0)
    return None if max(g) > 0.0 else x1**2 + x2**2 + 2 * x3**2 + x4**2 - 5 * x1 - 5 * x2 - 21 * x3 + 7 * x4


def max_of_kinks(x):
    """A max of absolute values (non-smooth, like max-max): 0 at (1, -0.5)."""
    return max(abs(x[0] - 1.0), 2.0 * abs(x[1] + 0.5), abs(x[0] + x[1] - 0.5))


CLASSICS = {
    # name: function, lower, upper, feasible start, optimum point, optimum value, point tolerance
    "box_1965": (box_1965, [0.0, 0.0], [6.0, 2 * S3], [1.0, 0.5], [3.0, S3], -1.0, 1e-4),
    "post_office": (post_office, [0.0] * 3, [42.0] * 3, [10.0] * 3, [24.0, 12.0, 12.0], -3456.0, 2e-2),
    "rosen_suzuki": (rosen_suzuki, [-3.0] * 4, [3.0] * 4, [0.0] * 4, [0.0, 1.0, 2.0, -1.0], -44.0, 5e-3),
    "max_of_kinks": (max_of_kinks, [-2.0, -2.0], [2.0, 2.0], [0.0, 0.0], [1.0, -0.5], 0.0, 1e-3),
}


@pytest.mark.parametrize("name", list(CLASSICS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_classic_optimum_is_found(name, seed):
    fun, lower, upper, x0, x_star, f_star, x_tol = CLASSICS[name]
    result = minimize(fun, lower, upper, x0, ComplexOptions(seed=seed, budget=3000))
    assert result.converged and result.status == "Converged"
    assert result.value == pytest.approx(f_star, rel=1e-5, abs=1e-4)
    np.testing.assert_allclose(result.x, x_star, atol=x_tol)
    assert result.evaluations == len(result.points) <= 3000
    assert result.iterations == len(result.history) - 1
    # the last vertices are all within the tolerances: the spreads that stopped it
    assert result.history[-1].value_spread <= 1e-6 and result.history[-1].point_spread <= 1e-4
    best = [h.values.min() for h in result.history]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))            # the best vertex never worsens


def test_same_seed_same_run_other_seed_other_run():
    fun, lower, upper, x0, *_ = CLASSICS["post_office"]
    a, b = (minimize(fun, lower, upper, x0, ComplexOptions(seed=7)) for _ in range(2))
    c = minimize(fun, lower, upper, x0, ComplexOptions(seed=8))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.history[-1].vertices, b.history[-1].vertices)
    assert a.evaluations == b.evaluations and a.value == b.value
    assert not np.array_equal(a.points[1:4], c.points[1:4])
    np.testing.assert_array_equal(a.points[0], x0)                    # x0 is the first vertex


def test_budget_is_never_exceeded():
    fun, lower, upper, x0, *_ = CLASSICS["rosen_suzuki"]
    calls = []
    result = minimize(lambda x: calls.append(1) or fun(x), lower, upper, x0, ComplexOptions(budget=37))
    assert result.status == "Budget_Exhausted" and not result.converged
    assert result.evaluations == len(calls) == 37
    assert result.value == np.nanmin(result.point_values)            # the best feasible point is kept


def test_points_never_leave_the_explicit_bounds():
    """The optimum of x1 + x2 sits on the lower bounds: reflections overshoot them and are set just inside."""
    lower, upper = np.array([0.0, -1.0]), np.array([1.0, 2.0])
    result = minimize(lambda x: x[0] + x[1], lower, upper, None, ComplexOptions(seed=3, budget=400))
    assert np.all(result.points >= lower) and np.all(result.points <= upper)
    assert np.any(result.points == lower + INSIDE * (upper - lower))   # set just inside, not on, the bound
    np.testing.assert_allclose(result.x, lower, atol=1e-4)


def test_starting_vertices_go_through_map_in_one_batch():
    fun, lower, upper, x0, *_ = CLASSICS["box_1965"]
    batches = []

    def recording_map(f, points):
        batches.append(len(points))
        return [f(p) for p in points]

    result = minimize(fun, lower, upper, x0, ComplexOptions(k=6, seed=0), map_fn=recording_map)
    assert batches[0] == 6                    # all k vertices at once
    assert all(b <= 6 for b in batches[1:])   # then only the ones that were infeasible, moved inwards
    assert len(batches) >= 2                  # some random vertices of Box's problem violate x2 <= x1/sqrt3
    assert result.converged and result.history[0].vertices.shape == (6, 2)
    assert not np.isnan(result.history[0].values).any()


def test_stop_keeps_the_best_vertex():
    fun, lower, upper, x0, *_ = CLASSICS["post_office"]
    stop, seen = threading.Event(), []

    def counting(x):
        seen.append(1)
        if len(seen) == 40:
            stop.set()
        return fun(x)

    result = minimize(counting, lower, upper, x0, stop=stop)
    assert result.status == "Interrupted_By_User" and not result.converged
    assert result.evaluations == 40 and result.value == np.nanmin(result.point_values)


def test_no_feasible_start_is_reported():
    result = minimize(lambda x: None, [0.0, 0.0], [1.0, 1.0], None, ComplexOptions(k=3))
    assert result.status == "No_Feasible_Start" and result.x is None and result.evaluations == 3


@pytest.mark.parametrize("lower,upper,x0,options,words", [
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(restarts=-1), "restarts = -1"),
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(time_limit=0.0), "time_limit = 0.0"),
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(k=2), "at least n + 1 = 3"),
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(budget=0), "budget = 0"),
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(budget=3), "less than the k = 4"),
    ([0.0, 1.0], [1.0, 1.0], None, ComplexOptions(), "variable 1: lower (1.0) must be < upper (1.0)"),
    ([0.0, 0.0], [1.0, math.inf], None, ComplexOptions(), "finite explicit bounds"),
    ([0.0, 0.0], [1.0, 1.0], [0.5, 2.0], ComplexOptions(), "within the bounds"),
    ([0.0, 0.0], [1.0, 1.0], None, ComplexOptions(alpha=0.0), "alpha"),
])
def test_bad_options_raise_clear_errors(lower, upper, x0, options, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        minimize(lambda x: 0.0, lower, upper, x0, options)


def two_basins(x):
    """A wide local minimum 0.3 at (-1, -1) and a narrow global one 0 at (1.5, 1.5)."""
    return min(0.3 + 0.2 * ((x[0] + 1) ** 2 + (x[1] + 1) ** 2), 4 * ((x[0] - 1.5) ** 2 + (x[1] - 1.5) ** 2))


def test_restart_from_the_best_vertex_leaves_a_local_minimum():
    """Seed 5: the complex collapses into the wide basin; a fresh complex around its best vertex finds the
    narrow one, and the next restart, no better, ends the run."""
    plain = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=5, budget=3000))
    again = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=5, budget=3000, restarts=5))
    assert plain.converged and plain.value == pytest.approx(0.3, abs=1e-6)
    assert again.converged and again.value == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(again.x, [1.5, 1.5], atol=1e-3)
    # the first restart's complex: the converged best vertex among k - 1 fresh random points
    fresh = again.history[plain.iterations + 1]
    assert any(np.allclose(v, plain.x) for v in fresh.vertices) and fresh.point_spread > 0.1
    assert again.evaluations < 3000 and len(again.history) == again.iterations + 1
    best = [h.values.min() for h in again.history]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))


def test_time_limit_ends_the_run_keeping_the_best():
    calls = []

    def slow(x):
        calls.append(1)
        time.sleep(0.01)
        return post_office(x)

    lower, upper = [0.0] * 3, [42.0] * 3
    result = minimize(slow, lower, upper, [10.0] * 3, ComplexOptions(budget=5000, time_limit=0.3))
    assert result.status == "Time_Limit_Reached" and not result.converged
    assert len(calls) == result.evaluations < 5000 and result.value == np.nanmin(result.point_values)


def test_restarts_stay_within_the_budget():
    """A budget that runs out between a convergence and the fresh complex: no complex is started."""
    first = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=5))
    budget = first.evaluations + 2                  # fewer than the k = 4 vertices of a fresh complex
    result = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=5, budget=budget, restarts=3))
    assert result.status == "Budget_Exhausted" and result.evaluations == first.evaluations <= budget
    assert result.value == first.value


# Complex-RF (Krus and Andersson 2003): the randomization factor and the forgetting factor
RF = {"randomization": 0.3, "forgetting": 0.3}
ROTATION = np.linalg.qr(np.random.default_rng(1).normal(size=(7, 7)))[0]


def rotated_chebyshev(x):
    """max_j j·|(Q(x − 0.3))_j| in 7 variables, 0 at x = 0.3: a max-type criterion whose kinks run
    obliquely to the axes (like max-max over muscles and points); Box's complex collapses on them."""
    return float(np.max(np.abs(ROTATION @ (np.asarray(x) - 0.3)) * np.arange(1, 8)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_randomization_keeps_the_complex_from_collapsing_on_kinks(seed):
    box = minimize(rotated_chebyshev, [-2.0] * 7, [2.0] * 7, None, ComplexOptions(seed=seed, budget=4000))
    rf = minimize(rotated_chebyshev, [-2.0] * 7, [2.0] * 7, None,
                  ComplexOptions(seed=seed, budget=4000, randomization=0.3))
    assert box.converged and box.value > 1e-3          # Box stops on a kink: 0.11, 0.067, 0.018
    assert rf.converged and rf.value < 2e-5            # Complex-RF goes on down to the optimum
    np.testing.assert_allclose(rf.x, 0.3, atol=2e-5)


@pytest.mark.parametrize("name,options,rel", [
    ("box_1965", RF, 1e-5), ("max_of_kinks", RF, 1e-5), ("post_office", {"forgetting": 0.3}, 1e-6),
    ("rosen_suzuki", {"forgetting": 0.3}, 1e-4),
    # the randomization's price at an optimum on an implicit constraint: perturbed reflections cross it, are
    # pulled back to the centroid, and the complex shrinks before it arrives (seed 1: 2.3 % short)
    ("post_office", {"randomization": 0.3}, 2.5e-2),
    # ... which restarts in a box of 0.2 of the ranges around the best vertex mostly make up (seed 1: 0.2 %)
    ("post_office", {"randomization": 0.3, "restarts": 5, "restart_scatter": 0.2}, 2e-3),
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_complex_rf_on_the_classic_problems(name, options, rel, seed):
    fun, lower, upper, x0, x_star, f_star, _ = CLASSICS[name]
    result = minimize(fun, lower, upper, x0, ComplexOptions(seed=seed, budget=5000, **options))
    assert result.converged
    assert result.value == pytest.approx(f_star, rel=rel, abs=1e-4)
    assert result.value == np.nanmin(result.point_values)            # the best point seen is the answer


def test_complex_rf_same_seed_same_run_and_off_is_box():
    fun, lower, upper, x0, *_ = CLASSICS["post_office"]
    a, b = (minimize(fun, lower, upper, x0, ComplexOptions(seed=7, **RF)) for _ in range(2))
    np.testing.assert_array_equal(a.points, b.points)
    assert a.value == b.value and a.evaluations == b.evaluations
    box = minimize(fun, lower, upper, x0, ComplexOptions(seed=7))
    off = minimize(fun, lower, upper, x0, ComplexOptions(seed=7, randomization=0.0, forgetting=0.0))
    np.testing.assert_array_equal(box.points, off.points)
    assert not np.array_equal(a.points[:len(box.points)], box.points[:len(a.points)])
    np.testing.assert_array_equal(a.points[:8], box.points[:8])      # the same starting complex


def test_forgetting_replaces_an_old_vertex_that_is_not_the_worst():
    """With the values aged, a vertex that stays becomes the one reflected: some iteration replaces a
    vertex whose value was not the largest (Box always replaces the worst)."""
    fun, lower, upper, x0, *_ = CLASSICS["post_office"]
    result = minimize(fun, lower, upper, x0, ComplexOptions(seed=3, forgetting=2.0, budget=400))
    replaced_not_worst = 0
    for before, after in zip(result.history, result.history[1:]):
        changed = np.flatnonzero(np.any(before.vertices != after.vertices, axis=1))
        if changed.size == 1 and before.values[changed[0]] < before.values.max():
            replaced_not_worst += 1
    assert replaced_not_worst > 0
    plain = minimize(fun, lower, upper, x0, ComplexOptions(seed=3, budget=400))
    for before, after in zip(plain.history, plain.history[1:]):
        changed = np.flatnonzero(np.any(before.vertices != after.vertices, axis=1))
        assert before.values[changed[0]] == before.values.max()


def test_restart_scatter_puts_the_fresh_complex_around_the_best_vertex():
    plain = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=5))
    again = minimize(two_basins, [-2, -2], [2, 2], [-1, -1],
                     ComplexOptions(seed=5, restarts=1, restart_scatter=0.1))
    fresh = again.history[plain.iterations + 1].vertices
    np.testing.assert_array_equal(fresh[0], plain.x)
    # 0.1 of the range 4 around the best vertex at (-1, -1): within ±0.2 of it
    assert np.all(np.abs(fresh - plain.x) <= 0.2 + 1e-12) and np.ptp(fresh, axis=0).max() > 0.05
    # at a bound the box is shifted inside, keeping its width
    from iid_pin.nlp.complex import _scatter_box
    low, high = _scatter_box(np.zeros(2), np.ones(2), np.array([0.0, 0.99]), 0.2)
    np.testing.assert_allclose(low, [0.0, 0.8]) and np.testing.assert_allclose(high, [0.2, 1.0])


@pytest.mark.parametrize("options,words", [
    (ComplexOptions(randomization=-0.1), "randomization = -0.1"),
    (ComplexOptions(forgetting=-1.0), "forgetting = -1.0"),
    (ComplexOptions(restart_scatter=0.0), "restart_scatter = 0.0"),
    (ComplexOptions(restart_scatter=1.5), "restart_scatter = 1.5"),
])
def test_bad_complex_rf_options_raise(options, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        minimize(lambda x: 0.0, [0.0, 0.0], [1.0, 1.0], None, options)


# Multi-start: independent complexes (seeds seed, seed + 1, ...), the budget shared, the best kept
def test_starts_are_the_runs_of_successive_seeds_and_the_best_wins():
    """Seed 8 alone collapses into the wide basin (0.3); seed 9 finds the narrow global one. Two starts from
    seed 8 are exactly those two runs one after the other (the second with what the first left of the
    budget), and the answer is the better one, whichever start found it."""
    one = {s: minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=s, budget=3000))
           for s in (8, 9, 10)}
    assert one[8].value == pytest.approx(0.3, abs=1e-6) and one[9].value == pytest.approx(0.0, abs=1e-6)
    assert one[10].value == pytest.approx(0.3, abs=1e-6)
    both = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=8, budget=6000, starts=2))
    assert both.converged and both.status == "Converged"
    assert both.value == one[9].value and np.array_equal(both.x, one[9].x)
    assert both.evaluations == one[8].evaluations + one[9].evaluations <= 6000
    np.testing.assert_array_equal(both.points, np.vstack([one[8].points, one[9].points]))
    assert len(both.history) == len(one[8].history) + len(one[9].history)
    # the better start first: it is kept though the second ends worse
    rev = minimize(two_basins, [-2, -2], [2, 2], [-1, -1], ComplexOptions(seed=9, budget=6000, starts=2))
    assert rev.value == one[9].value and np.array_equal(rev.x, one[9].x)
    assert rev.evaluations == one[9].evaluations + one[10].evaluations


def test_starts_share_the_budget():
    """Each start gets an equal share of what is left: the first budget // starts, and the run never exceeds
    the budget."""
    result = minimize(rotated_chebyshev, [-2.0] * 7, [2.0] * 7, None, ComplexOptions(seed=0, budget=900, starts=3))
    alone = minimize(rotated_chebyshev, [-2.0] * 7, [2.0] * 7, None, ComplexOptions(seed=0, budget=300))
    assert alone.status == "Budget_Exhausted" and alone.evaluations == 300
    np.testing.assert_array_equal(result.points[:300], alone.points)
    assert result.evaluations == 900 and result.status == "Budget_Exhausted"
    assert result.value == np.nanmin(result.point_values)


def test_starts_stop_at_the_time_limit():
    def slow(x):
        time.sleep(0.005)
        return post_office(x)

    result = minimize(slow, [0.0] * 3, [42.0] * 3, [10.0] * 3, ComplexOptions(budget=5000, starts=4, time_limit=0.3))
    assert result.status == "Time_Limit_Reached" and not result.converged and result.evaluations < 1250


@pytest.mark.parametrize("options,words", [
    (ComplexOptions(starts=0), "starts = 0"),
    (ComplexOptions(starts=3, budget=10), "budget = 10 is less than starts × k = 3 × 4"),
])
def test_bad_starts_raise(options, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        minimize(lambda x: 0.0, [0.0, 0.0], [1.0, 1.0], None, options)


def test_the_method_works_in_fractions_of_the_bound_ranges():
    """Box's moves (centroid, over-reflection, halving towards the centroid or the best) are affine, and the
    random vertices, the bound handling and the spreads are in fractions of each bound range: the same problem
    in other units (one variable ×1000 and shifted, like N m against rad) is the same run, point for point."""
    scale, shift = np.array([1000.0, 1.0, 0.01, 1.0, 1.0, 1.0, 1.0]), np.array([5.0, 0.0, -1.0, 0, 0, 0, 0])
    options = ComplexOptions(seed=2, budget=600)
    plain = minimize(rotated_chebyshev, [-2.0] * 7, [2.0] * 7, None, options)
    units = minimize(lambda y: rotated_chebyshev((y - shift) / scale), -2.0 * scale + shift, 2.0 * scale + shift,
                     None, options)
    np.testing.assert_allclose((units.points - shift) / scale, plain.points, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(units.point_values, plain.point_values, rtol=1e-9, atol=1e-12)
    assert [h.point_spread for h in units.history] == pytest.approx([h.point_spread for h in plain.history])


def test_line_scan_evaluates_the_segment_warm_started_in_order(monkeypatch):
    """compare.line_scan: the criterion at evenly spaced designs from a to b, each solve warm-started from the
    last successful one, None where a solve failed; scan_row says whether it only decreases."""
    from iid_pin.solve import inner
    from iid_pin.studies import compare_complex as compare
    seen = []

    def fake(_inner, names, design, warm, criterion, term):
        seen.append((design.copy(), warm))
        value = None if abs(design[0] - 0.5) < 1e-12 else float(abs(design[0] - 0.8))
        return inner.Evaluation(value, "ok", 1, 0.0, None if value is None else design.copy())

    monkeypatch.setattr(inner, "evaluate", fake)
    values = compare.line_scan(None, ["x", "y"], [0.0, 1.0], [1.0, 0.0], points=5)
    np.testing.assert_allclose([d for d, _ in seen], [[0, 1], [0.25, 0.75], [0.5, 0.5], [0.75, 0.25], [1, 0]])
    assert values[2] is None and values[:2] == pytest.approx([0.8, 0.55]) and values[3:] == pytest.approx([0.05, 0.2])
    assert seen[0][1] is None and np.allclose(seen[3][1], [0.25, 0.75])   # warm from the last success
    assert compare.scan_row("a", values).startswith("| a | no | 0.80000 |")
    assert compare.scan_row("b", [0.3, 0.2, None, 0.1]).startswith("| b | yes | 0.30000 |")


# A global stage: starting vertices drawn until k are feasible (initial = "feasible_random")
def narrow_post_office(x):
    """The post-office problem with a second implicit constraint, x1 >= x2 + x3, that leaves 8 % of the
    random points in the bounds feasible (the optimum (24, 12, 12) is on its boundary)."""
    return None if x[0] < x[1] + x[2] else post_office(x)


def _start_evaluations(result) -> int:
    """The evaluations the starting complex took (the history's first record is taken after them)."""
    return result.history[0].evaluations


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_feasible_random_start_draws_until_every_vertex_is_feasible(seed):
    """Every starting vertex is x0 or one of the uniform draws, as drawn (none moved halfway), all feasible; the
    draws are the seed's uniform stream in order, the infeasible ones counted in the evaluations. Box's start
    from the same seed moves some vertices (they are not draws)."""
    lower, upper, x0 = np.zeros(3), np.full(3, 42.0), np.array([10.0, 4.0, 4.0])
    options = ComplexOptions(seed=seed, budget=3000, initial="feasible_random", initial_draws=500)
    result = minimize(narrow_post_office, lower, upper, x0, options)
    e = _start_evaluations(result)
    draws = lower + np.random.default_rng(seed).random((e - 1, 3)) * (upper - lower)
    np.testing.assert_array_equal(result.points[:e], np.vstack([x0, draws]))
    feasible = ~np.isnan(result.point_values[:e])
    assert feasible.sum() == 6 and feasible[-1]                 # stopped at the k-th feasible draw
    assert np.isnan(result.point_values[:e]).sum() >= 20        # most draws violate the implicit constraints
    np.testing.assert_array_equal(result.history[0].vertices, result.points[:e][feasible])
    assert result.converged and result.value == pytest.approx(-3456.0, rel=1e-5)
    box = minimize(narrow_post_office, lower, upper, x0, ComplexOptions(seed=seed, budget=3000))
    moved = [not any(np.array_equal(v, d) for d in np.vstack([x0, draws])) for v in box.history[0].vertices]
    assert any(moved)


def test_feasible_random_start_same_seed_same_run():
    lower, upper, x0 = np.zeros(3), np.full(3, 42.0), np.array([10.0, 4.0, 4.0])
    a, b, c = (minimize(narrow_post_office, lower, upper, x0, ComplexOptions(seed=s, initial="feasible_random"))
               for s in (4, 4, 5))
    np.testing.assert_array_equal(a.points, b.points)
    assert a.value == b.value and a.evaluations == b.evaluations
    assert not np.array_equal(a.history[0].vertices, c.history[0].vertices)


def test_feasible_random_start_falls_back_to_box_when_the_draws_run_out():
    """With 8 draws (fewer of them feasible than k − 1), the draws are taken as they come, then the complex is
    filled with the last infeasible draws moved halfway in, as Box's start does; it still converges."""
    lower, upper, x0 = np.zeros(3), np.full(3, 42.0), np.array([10.0, 4.0, 4.0])
    result = minimize(narrow_post_office, lower, upper, x0,
                      ComplexOptions(seed=0, budget=3000, initial="feasible_random", initial_draws=8))
    draws = lower + np.random.default_rng(0).random((8, 3)) * (upper - lower)
    np.testing.assert_array_equal(result.points[1:9], draws)   # x0, the 8 draws, then Box's moves
    assert (~np.isnan(result.point_values[1:9])).sum() < 5
    assert _start_evaluations(result) > 9 and not np.isnan(result.history[0].values).any()
    assert result.converged and result.value == pytest.approx(-3456.0, rel=1e-5)


def test_initial_scatter_draws_the_starting_vertices_around_x0():
    """initial_scatter = 0.2: every point of the start within ±0.1 of each range around x0 (Box's start and
    the feasible one alike: Box's moves stay in the box, which is convex); the box is shifted inside the
    bounds where x0 is near one."""
    lower, upper, x0 = np.zeros(3), np.full(3, 42.0), np.array([10.0, 4.0, 4.0])
    for initial in ("box", "feasible_random"):
        result = minimize(narrow_post_office, lower, upper, x0,
                          ComplexOptions(seed=1, budget=400, initial=initial, initial_scatter=0.2))
        start = result.points[:_start_evaluations(result)]
        assert np.all(start[:, 0] >= 10.0 - 4.2 - 1e-12) and np.all(start[:, 0] <= 10.0 + 4.2 + 1e-12)
        assert np.all(start[:, 1:] >= 0.0) and np.all(start[:, 1:] <= 8.4 + 1e-12)   # shifted: [0, 8.4]
        assert np.ptp(start, axis=0).min() > 1.0


def test_feasible_random_start_with_no_feasible_draw_is_no_feasible_start():
    result = minimize(lambda x: None, [0.0, 0.0], [1.0, 1.0], None,
                      ComplexOptions(k=3, initial="feasible_random", initial_draws=7))
    assert result.status == "No_Feasible_Start" and result.x is None and result.evaluations == 7


@pytest.mark.parametrize("options,words", [
    (ComplexOptions(initial="feasible"), "initial = 'feasible'"),
    (ComplexOptions(initial="feasible_random", initial_draws=0), "initial_draws = 0"),
    (ComplexOptions(initial_scatter=0.0), "initial_scatter = 0.0"),
    (ComplexOptions(initial_scatter=1.5), "initial_scatter = 1.5"),
])
def test_bad_initial_options_raise(options, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        minimize(lambda x: 0.0, [0.0, 0.0], [1.0, 1.0], None, options)
