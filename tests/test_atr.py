"""Chapter VII, Secs. 7.2, 7.3, 7.6: look angles for target recognition, each function
against an independent computation (brute force over angles, adaptive quadrature)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from routeplan import atr
from routeplan.errors import InputError

SIDES = [(1.0, 2.0), (2.0, 1.0), (1.0, 1.0), (3.0, 0.4), (0.7, 5.0)]


def _branch_form(theta, a, b):
    """Eq. (7.1) exactly as printed: four branches over [0, 2π)."""
    t = theta % (2 * math.pi)
    if t <= math.pi / 2:
        v = a * math.cos(t) + b * math.sin(t)
    elif t <= math.pi:
        v = -a * math.cos(t) + b * math.sin(t)
    elif t <= 3 * math.pi / 2:
        v = -a * math.cos(t) - b * math.sin(t)
    else:
        v = a * math.cos(t) - b * math.sin(t)
    return v / (a + b)


@pytest.mark.parametrize("a,b", SIDES)
def test_probability_is_the_printed_four_branches_at_any_angle(a, b):
    thetas = np.linspace(-7, 7, 401)
    got = atr.classification_probability(thetas, a, b)
    want = [_branch_form(t, a, b) for t in thetas]
    assert np.max(np.abs(got - want)) < 1e-15
    assert atr.classification_probability(0.3, a, b) == pytest.approx(_branch_form(0.3, a, b), abs=1e-16)
    assert np.all(got > 0)


@pytest.mark.parametrize("a,b", SIDES)
def test_best_aspect_agrees_with_a_brute_force_search(a, b):
    best = atr.best_aspect(a, b)
    grid = np.linspace(-math.pi, math.pi, 2_000_001)
    rho = atr.classification_probability(grid, a, b)
    assert best.probability == pytest.approx(rho.max(), abs=1e-12)
    assert best.probability == pytest.approx(math.hypot(a, b) / (a + b), abs=1e-15)
    # all four maximisers, each a local maximum found by the grid
    peaks = grid[(rho >= rho.max() - 1e-12)]
    assert len(best.maximisers) == 4
    for m in best.maximisers:
        assert np.min(np.abs(peaks - m)) < 1e-5
        assert atr.classification_probability(m, a, b) == pytest.approx(best.probability, abs=1e-15)


def test_the_seed_printed_set_of_maximisers_is_wrong():
    a, b = 1.0, 2.0
    theta = math.atan(b / a)
    best = atr.best_aspect(a, b).probability
    # printed: {π/2 + Arctan(b/a), −Arctan(b/a), −π/2 − Arctan(b/a)}; the first and last are not maxima
    assert atr.classification_probability(math.pi / 2 + theta, a, b) < best - 0.05
    assert atr.classification_probability(-math.pi / 2 - theta, a, b) < best - 0.05
    assert atr.classification_probability(-theta, a, b) == pytest.approx(best, abs=1e-15)


def test_multi_look_is_one_minus_the_product_of_misses():
    a, b = 1.0, 3.0
    looks = [0.1, 1.0, 2.5]
    rho = [atr.classification_probability(t, a, b) for t in looks]
    want = 1 - (1 - rho[0]) * (1 - rho[1]) * (1 - rho[2])
    assert atr.multi_look_probability(looks, a, b) == pytest.approx(want, abs=1e-15)
    two = atr.multi_look_probability([0.2, 0.9], a, b)
    r1, r2 = (atr.classification_probability(t, a, b) for t in (0.2, 0.9))
    assert two == pytest.approx(r1 + r2 - r1 * r2, abs=1e-15)  # Eq. (7.6)
    batch = atr.multi_look_probability(np.array([[0.2, 0.9], [0.1, 0.1]]), a, b)
    assert batch.shape == (2,) and batch[0] == pytest.approx(two, abs=1e-15)


def _uniform_average_by_quadrature(delta, a, b):
    def f(t):
        r1 = atr.classification_probability(t, a, b)
        r2 = atr.classification_probability(t + delta, a, b)
        return r1 + r2 - r1 * r2
    kinks = sorted({k * math.pi / 2 - s for k in range(0, 5) for s in (0.0, delta) if 0 < k * math.pi / 2 - s < math.pi})
    return quad(f, 0, math.pi, points=kinks, epsabs=1e-14, epsrel=1e-13, limit=200)[0] / math.pi


@pytest.mark.parametrize("a,b", SIDES)
@pytest.mark.parametrize("delta", [0.0, 0.4, 1.1, math.pi / 2, 2.0, -0.7])
def test_uniform_two_look_average_matches_quadrature(a, b, delta):
    assert atr.second_look_average(delta, a, b) == pytest.approx(_uniform_average_by_quadrature(delta, a, b),
                                                                 abs=1e-13)


@pytest.mark.parametrize("a,b", SIDES + [(1.0, 1.2), (1.0, 1.9)])
def test_best_second_look_is_the_brute_force_maximum(a, b):
    res = atr.best_second_look(a, b)
    grid = np.linspace(0, math.pi / 2, 20001)
    values = np.array([atr.second_look_average(d, a, b) for d in grid])
    assert res.probability >= values.max() - 1e-15
    assert res.probability == pytest.approx(values.max(), abs=1e-9)
    assert res.delta == pytest.approx(grid[np.argmax(values)], abs=2e-4)
    # symmetric in the sides (a quarter turn of the target)
    assert atr.best_second_look(b, a).delta == pytest.approx(res.delta, abs=1e-12)


def test_a_square_wants_45_degrees_not_zero():
    assert math.degrees(atr.best_second_look(1.0, 1.0).delta) == pytest.approx(45.0, abs=1e-9)
    assert atr.best_second_look(1.0, 1.0, model="printed").delta == 0.0
    # an elongated target: a quarter turn
    assert atr.best_second_look(1.0, 4.0).delta == pytest.approx(math.pi / 2, abs=1e-15)


TABLE_7_1 = {1: 0.0, 2: 26.0180, 3: 37.8579, 4: 44.4394, 5: 48.5994}


@pytest.mark.parametrize("ratio,degrees", sorted(TABLE_7_1.items()))
def test_printed_model_reproduces_table_7_1(ratio, degrees):
    assert math.degrees(atr.best_second_look(1.0, ratio, model="printed").delta) == pytest.approx(degrees, abs=5e-5)


def test_table_7_1_last_row_is_wrong():
    # Eq. (7.8) at b/a = 6 gives 51.46°, not the printed 57.3850°
    d = math.degrees(atr.best_second_look(1.0, 6.0, model="printed").delta)
    assert d == pytest.approx(51.4596, abs=1e-4)
    assert abs(d - 57.3850) > 5


def test_printed_model_is_the_first_quadrant_branch_integrated():
    a, b = 1.0, 2.0

    def first_branch(t):
        return (a * math.cos(t) + b * math.sin(t)) / (a + b)

    for delta in (0.0, 0.45, 1.2):
        f = lambda t: first_branch(t) + first_branch(t + delta) - first_branch(t) * first_branch(t + delta)  # noqa: E731
        want = quad(f, 0, math.pi / 2, epsabs=1e-14, epsrel=1e-13)[0] / (math.pi / 2)
        assert atr.second_look_average(delta, a, b, model="printed") == pytest.approx(want, abs=1e-14)
    # past π/2 that branch is negative: not a probability
    assert first_branch(math.pi - 0.1) < 0


@pytest.mark.parametrize("r", [0.25, 1.0, 2.0, 7.0])
def test_feedback_average_matches_quadrature(r):
    a, b = 1.0, r
    p_star = math.hypot(a, b) / (a + b)
    want = quad(lambda t: p_star + (1 - p_star) * atr.classification_probability(t, a, b), 0, math.pi / 2,
                epsabs=1e-14, epsrel=1e-13)[0] / (math.pi / 2)
    assert atr.feedback_two_look_average(r) == pytest.approx(want, abs=1e-14)


def test_approach_headings_view_the_target_at_the_commanded_aspect():
    axis, xi = 0.3, 0.5
    heads = atr.approach_headings(axis, xi)
    assert len(heads) == 4 and list(heads) == sorted(heads)
    for h in heads:
        assert -math.pi < h <= math.pi
        assert atr.classification_probability(h - axis, 1.0, 2.0) == pytest.approx(
            atr.classification_probability(xi, 1.0, 2.0), abs=1e-14)
    assert len(atr.approach_headings(0.0, 0.0)) == 2


@pytest.mark.parametrize("call", [
    lambda: atr.classification_probability(0.1, 0.0, 1.0),
    lambda: atr.classification_probability(0.1, 1.0, float("nan")),
    lambda: atr.classification_probability(float("inf"), 1.0, 1.0),
    lambda: atr.best_second_look(1.0, 2.0, model="gaussian"),
    lambda: atr.feedback_two_look_average(-1.0),
    lambda: atr.approach_headings(float("nan"), 0.1),
    lambda: atr.best_aspect(True, 1.0),
])
def test_bad_arguments_are_input_errors(call):
    with pytest.raises(InputError):
        call()
