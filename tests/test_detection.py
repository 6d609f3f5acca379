"""Detection probability: the single-look curves against published values and
independent integrals, and the hazard model of a route."""

import math

import mpmath as mp
import numpy as np
import pytest
from scipy import integrate

from routeplan import Constraints, Detection, Scenario, Threat, plan
from routeplan.detection import (
    albersheim_pd,
    albersheim_snr,
    calibrated_power,
    hazard_probability,
    nonfluctuating_pd,
    north_pd,
    required_snr,
    swerling1_pd,
)
from routeplan.errors import InputError
from routeplan.flight import FlightPath, Pose
from routeplan.planning.results import Status


def test_steady_target_matches_the_published_required_snr():
    """sdr.min_snr(0.9, 1e-6, detector="square-law") = 13.183490056794499 dB (one complex
    sample; for one sample the square-law and envelope detectors are the same test)."""
    assert required_snr(0.9, 1e-6) == pytest.approx(13.183490056794499, abs=1e-6)
    assert float(nonfluctuating_pd(13.183490056794499, 1e-6)) == pytest.approx(0.9, abs=1e-12)


def test_albersheim_is_its_published_equation_and_inverts_exactly():
    with mp.workdps(30):
        for pd, pfa, n in [(0.9, 1e-6, 1), (0.5, 1e-4, 10), (0.99, 1e-8, 100), (0.1, 1e-3, 3)]:
            a = mp.log(mp.mpf("0.62") / mp.mpf(pfa))
            b = mp.log(mp.mpf(pd) / (1 - mp.mpf(pd)))
            want = -5 * mp.log10(n) + (mp.mpf("6.2") + mp.mpf("4.54") / mp.sqrt(n + mp.mpf("0.44"))) * mp.log10(
                a + mp.mpf("0.12") * a * b + mp.mpf("1.7") * b)
            got = float(albersheim_snr(pd, pfa, n))
            assert got == pytest.approx(float(want), abs=1e-9)  # dB
            assert float(albersheim_pd(got, pfa, n)) == pytest.approx(pd, abs=1e-12)


def test_albersheim_follows_the_exact_curve_where_detection_is_likely():
    """Within 0.1 dB of the exact steady-target curve for Pd 0.5 to 0.9 (measured: at most
    0.08 dB). At Pd = 0.1 it falls short of the 0.2 dB usually quoted: 4.1 dB low at
    Pfa = 1e-3, 1.2 dB at 1e-5 (documented in routeplan.detection)."""
    for pd in (0.5, 0.7, 0.9):
        for pfa in (1e-3, 1e-5, 1e-7):
            assert abs(float(albersheim_snr(pd, pfa)) - required_snr(pd, pfa)) < 0.1
    assert required_snr(0.1, 1e-3) - float(albersheim_snr(0.1, 1e-3)) > 4.0


def test_swerling1_is_the_steady_curve_averaged_over_a_rayleigh_target():
    """Pd_I(S) = ∫ Pd_0(s) e^{-s/S} ds / S: the closed form against the integral."""
    for snr_db, pfa in [(10.0, 1e-6), (20.0, 1e-8), (3.0, 1e-2)]:
        mean = 10 ** (snr_db / 10)

        def f(s):
            return float(nonfluctuating_pd(10 * math.log10(s), pfa)) * math.exp(-s / mean) / mean if s > 0 else 0.0

        avg, _ = integrate.quad(f, 0, 60 * mean, limit=400, epsabs=1e-13, epsrel=1e-12)
        assert float(swerling1_pd(snr_db, pfa)) == pytest.approx(avg, abs=1e-9)
    assert required_snr(0.9, 1e-6, "swerling1") == pytest.approx(10 * math.log10(math.log(1e-6) / math.log(0.9) - 1),
                                                                 abs=1e-12)


def test_north_approximates_the_steady_curve():
    for pd in (0.5, 0.9, 0.99):
        for pfa in (1e-4, 1e-6, 1e-10):
            assert abs(required_snr(pd, pfa, "north") - required_snr(pd, pfa)) < 0.1  # dB
    assert float(north_pd(60.0, 1e-6)) == pytest.approx(1.0)


def test_bad_probabilities_are_refused():
    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(InputError, match="pfa must be in"):
            swerling1_pd(10.0, bad)
    with pytest.raises(InputError, match="model must be one of"):
        required_snr(0.9, 1e-6, "swerling7")
    with pytest.raises(InputError, match="cumulative hazard"):
        hazard_probability(-1.0)


@pytest.mark.parametrize("law", [4, 2])
def test_a_calibrated_threat_detects_with_the_stated_probability_on_its_dwell(law):
    """Fly a circle of radius R0 round the site for exactly the dwell: P_d = P_0."""
    r0, p0, dwell = 12.0, 0.3, 7.5
    power = calibrated_power(r0, p0, dwell, law)
    kind = "radar" if law == 4 else "passive"
    scn = Scenario([Threat("T", (0.0, 0.0), power, kind, detection=Detection())], (r0, 0.0), (r0, 40.0))
    arc = FlightPath(Pose(r0, 0.0, math.pi / 2), r0, [("L", dwell)])
    h = arc.exposure(scn)
    assert hazard_probability(h) == pytest.approx(p0, rel=1e-13)


def test_a_plan_reports_the_hazard_model_probabilities():
    threats = [Threat("A", (0.0, 0.6), 0.02, detection=Detection(3.0)),
               Threat("B", (1.0, -0.7), 0.03, detection=Detection(0.5)), Threat("C", (2.0, 1.0), 0.01)]
    scn = Scenario(threats, (-1.0, 0.0), (3.0, 0.0))
    res = plan(scn)
    e = res.per_threat_exposure
    assert res.per_threat_detection_probability == pytest.approx(
        {"A": -math.expm1(-3.0 * e["A"]), "B": -math.expm1(-0.5 * e["B"])}, rel=1e-14)
    assert res.detection_probability == pytest.approx(-math.expm1(-(3.0 * e["A"] + 0.5 * e["B"])), rel=1e-14)
    d = res.to_dict()
    assert set(d["per_threat_detection_probability"]) == {"A", "B"}


def test_minimising_detection_is_minimising_exposure_with_scaled_powers():
    base = [("A", (0.0, 0.6), 1.0, 4.0), ("B", (1.0, -0.5), 2.0, 0.25), ("C", (2.2, 0.4), 1.0, 1.0)]
    hazard = Scenario([Threat(i, p, w, detection=Detection(k)) for i, p, w, k in base], (-1.0, 0.0), (3.0, 0.0),
                      objective="detection")
    scaled = Scenario([Threat(i, p, w * k) for i, p, w, k in base], (-1.0, 0.0), (3.0, 0.0))
    a, b = plan(hazard), plan(scaled)
    assert a.objective == pytest.approx(b.exposure, rel=1e-9)
    assert np.allclose(a.waypoints, b.waypoints, atol=1e-9)
    assert a.exposure == pytest.approx(sum(a.per_threat_exposure.values()), rel=1e-12)  # unscaled
    assert a.objective == pytest.approx(-math.log1p(-a.detection_probability), rel=1e-12)


def _limited(p):
    threats = [Threat("A", (0.0, 0.3), 0.05, detection=Detection()),
               Threat("B", (1.5, -0.4), 0.05, detection=Detection())]
    return Scenario(threats, (-2.0, 0.0), (3.5, 0.0), constraints=Constraints(max_detection_probability=p))


def test_max_detection_probability_is_met_by_a_route_no_longer_than_needed():
    unconstrained = plan(_limited(0.999).replace(constraints=Constraints()))
    least = plan(_limited(0.999).replace(objective="detection", constraints=Constraints()))
    p = 0.5 * (least.detection_probability + _straight_probability())
    res = plan(_limited(p))
    assert res.success and res.detection_probability <= p
    assert res.length < least.length  # it spends the allowance on a shorter route
    assert unconstrained.length >= res.length - 1e-9
    assert "length price" in res.message


def _straight_probability():
    s = _limited(0.5)
    h = s.exposure_field.route_exposure(np.array([s.start, s.goal]))
    return -math.expm1(-h)


def test_an_unreachable_detection_limit_is_infeasible_not_silent():
    least = plan(_limited(0.5).replace(objective="detection", constraints=Constraints()))
    res = plan(_limited(least.detection_probability / 2))
    assert res.status == Status.INFEASIBLE and not res.success
    assert "no route meets max_detection_probability" in res.message
    assert res.to_dict()["status"] == "infeasible"


def test_a_detection_limit_the_straight_route_meets_gives_the_straight_route():
    res = plan(_limited(min(0.999, _straight_probability() * 1.01)))
    assert len(res.waypoints) == 2 and res.success


def test_edges_and_defaults_of_the_detection_functions():
    assert hazard_probability(0.0) == 0.0  # no hazard, no detection (accepted, not refused)
    assert hazard_probability(1e-20) == pytest.approx(1e-20, rel=1e-15)  # expm1: exact for small hazards
    # the default law is the radar's, and a dwell shorter than one unit is a dwell
    assert calibrated_power(2.0, 0.5, 0.25) == pytest.approx(-math.log(0.5) * 2.0**4 / 0.25, rel=1e-15)
    assert calibrated_power(2.0, 0.5, 0.25, law=2) == pytest.approx(-math.log(0.5) * 2.0**2 / 0.25, rel=1e-15)
    # one pulse is the default of both directions of Albersheim's equation
    assert albersheim_pd(12.0, 1e-6) == albersheim_pd(12.0, 1e-6, 1)
    assert float(albersheim_snr(0.8, 1e-6)) == float(albersheim_snr(0.8, 1e-6, 1))
    with pytest.raises(InputError, match="dwell must be"):
        calibrated_power(2.0, 0.5, 0.0)
