"""The study generator's rules, one at a time: endpoints where the spec puts them,
counts and powers from their distributions, clustered and corridor placement, no-fly
zones clear of everything, altitude and ranges, the bounds, the errors it raises when
its rules cannot be met, and a digest that sees every number."""

import math

import numpy as np
import pytest
import shapely

from routeplan.analysis.study.generate import (
    GenerationError,
    _draw_count,
    generate_scenario,
    scenario_digest,
    trial_rng,
)
from routeplan.analysis.study.spec import CountSpec, GeneratorSpec


def _gen(**spec):
    return GeneratorSpec.model_validate(spec)


def test_field_side_from_density_or_side():
    assert _gen().field_side(20) == pytest.approx(math.sqrt(20 / 0.3125), rel=1e-15)
    assert _gen(density=2.0).field_side(50) == pytest.approx(5.0, rel=1e-15)
    assert _gen(side=7).field_side(50) == 7.0
    assert _gen().field_side(0) == pytest.approx(math.sqrt(1 / 0.3125))


@pytest.mark.parametrize("placement, start, goal", [("corners", (-0.1, -0.1), (1.1, 1.1)),
                                                    ("edges", (-0.1, 0.5), (1.1, 0.5))])
def test_fixed_endpoints_sit_outside_the_field_by_the_margin(placement, start, goal):
    g = _gen(threats=9, side=10.0, endpoints={"placement": placement, "margin": 0.1})
    s = generate_scenario(g, 3, 0)
    np.testing.assert_allclose(s.start, 10.0 * np.array(start), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.goal, 10.0 * np.array(goal), rtol=0, atol=1e-12)
    # the bounds: the field and the endpoints, grown by bounds_margin sides
    pad = g.bounds_margin * 10.0
    lo = np.minimum(np.minimum(s.start, s.goal), 0.0) - pad
    hi = np.maximum(np.maximum(s.start, s.goal), 10.0) + pad
    assert s.bounds == pytest.approx((lo[0], lo[1], hi[0], hi[1]), abs=1e-12)
    assert s.name == "trial-0" and generate_scenario(g, 3, 0, name="x").name == "x"


def test_random_endpoints_inside_the_field_and_apart():
    g = _gen(threats=5, side=4.0, endpoints={"placement": "random", "min_separation": 0.9})
    for trial in range(20):
        s = generate_scenario(g, 1, trial)
        for p in (s.start, s.goal):
            assert np.all((p >= 0) & (p <= 4.0))
        assert np.hypot(*(s.goal - s.start)) >= 0.9 * 4.0
    impossible = _gen(threats=5, side=4.0, endpoints={"placement": "random", "min_separation": 1.2})
    rng_ok = 0
    for trial in range(3):
        try:
            generate_scenario(impossible, 1, trial)
            rng_ok += 1
        except GenerationError as err:
            assert "no start/goal pair 1.2 field sides apart" in str(err)
    assert rng_ok < 3


def test_counts_come_from_their_forms():
    rng = trial_rng(0, 0)
    assert {_draw_count(CountSpec(choices=[3, 8]), rng) for _ in range(200)} == {3, 8}
    lin = [_draw_count(CountSpec(min=2, max=4), rng) for _ in range(300)]
    assert set(lin) == {2, 3, 4}  # both ends included
    log = np.array([_draw_count(CountSpec(min=10, max=1000, scale="log"), rng) for _ in range(2000)])
    assert log.min() >= 10 and log.max() <= 1000
    # log-uniform: as many below the geometric mean (100) as above it
    assert abs(np.mean(log < 100) - 0.5) < 0.05
    assert np.mean(log < 505) > 0.8  # far from uniform on [10, 1000]


def test_powers_follow_their_distribution():
    n = 400
    const = generate_scenario(_gen(threats=n, power=2.5), 1, 0).threat_arrays()[1]
    assert np.all(const == 2.5)
    uni = generate_scenario(_gen(threats=n, power={"distribution": "uniform", "low": 0.5, "high": 3.0}), 1, 0)
    p = uni.threat_arrays()[1]
    assert p.min() >= 0.5 and p.max() <= 3.0 and abs(p.mean() - 1.75) < 0.1
    logn = generate_scenario(_gen(threats=n, power={"distribution": "lognormal", "mean": 0.3, "sigma": 0.4}), 1, 0)
    lp = np.log(logn.threat_arrays()[1])
    assert abs(lp.mean() - 0.3) < 0.06 and abs(lp.std() - 0.4) < 0.05


def test_passive_sensors_are_named_and_counted():
    s = generate_scenario(_gen(threats=10, passive_fraction=0.3), 2, 0)
    kinds = {t.id: t.kind for t in s.threats}
    assert sum(k == "passive" for k in kinds.values()) == 3
    assert all(i.startswith("P") == (k == "passive") and i[1:] .isdigit() for i, k in kinds.items())


def test_clustered_sites_gather_around_their_centres():
    g = _gen(threats=300, side=10.0, placement={"kind": "clustered", "clusters": 2, "spread": 0.02},
             endpoints={"clearance": 0.0})
    sites = generate_scenario(g, 4, 0).threat_arrays()[0]
    # two clusters of spread 0.2: every site within 5 spreads of one of two points
    from scipy.cluster.vq import kmeans2

    centres, label = kmeans2(sites, 2, seed=1, minit="++")
    d = np.hypot(*(sites - centres[label]).T)
    assert d.max() < 5 * 0.2 and np.all((centres >= 1.0 - 1.0) & (centres <= 9.0 + 1.0))


def test_threats_are_redrawn_away_from_the_endpoints(monkeypatch):
    g = _gen(threats=200, side=5.0, endpoints={"placement": "random", "clearance": 0.2})
    for trial in range(3):
        s = generate_scenario(g, 9, trial)
        sites = s.threat_arrays()[0]
        for p in (s.start, s.goal):
            assert np.hypot(*(sites - p).T).min() >= 0.2 * 5.0
    from routeplan.analysis.study import generate

    packed = _gen(threats=2000, side=1.0, endpoints={"placement": "random", "clearance": 0.49})
    generate_scenario(packed, 9, 0)  # redrawn until clear
    monkeypatch.setattr(generate, "_ATTEMPTS", 1)  # one redraw is not enough for 2000 threats
    with pytest.raises(GenerationError, match="lower endpoints.clearance"):
        generate_scenario(packed, 9, 0)


def test_no_fly_zones_are_clear_disjoint_and_of_their_size():
    g = _gen(threats=12, side=10.0, no_fly={"count": 3, "radius": 0.08, "vertices": 5})
    for trial in range(4):
        s = generate_scenario(g, 6, trial)
        assert [z.id for z in s.no_fly] == ["Z0", "Z1", "Z2"]
        shapes = [shapely.Polygon(z.polygon) for z in s.no_fly]
        clearance = g.endpoints.clearance * 10.0
        for i, (z, shp) in enumerate(zip(s.no_fly, shapes)):
            assert len(z.polygon) == 5
            assert np.all((z.polygon >= 0.0) & (z.polygon <= 10.0))
            pairwise = np.hypot(*(z.polygon[:, None] - z.polygon[None]).transpose(2, 0, 1))
            assert pairwise.max() <= 2 * 0.8  # within the radius (0.08 sides) of a centre
            assert shp.area >= 0.05 * 0.8**2
            for p in np.vstack([s.threat_arrays()[0], [s.start, s.goal]]):
                assert shp.distance(shapely.Point(p)) > clearance
            for other in shapes[i + 1:]:
                assert not shp.intersects(other)
    crowded = _gen(threats=5, side=1.0, no_fly={"count": 40, "radius": 0.3})
    with pytest.raises(GenerationError, match="could not place no-fly zone"):
        generate_scenario(crowded, 6, 0)


def test_altitude_and_ranges_in_field_sides():
    g = _gen(threats=30, side=8.0, altitude=[0.01, 0.02], max_range=[0.1, 0.3])
    s = generate_scenario(g, 2, 1)
    assert 0.08 <= s.altitude <= 0.16
    r = np.array([t.max_range for t in s.threats])
    assert r.min() >= 0.8 and r.max() <= 2.4 and np.ptp(r) > 0  # drawn per threat
    fixed = generate_scenario(_gen(threats=3, side=8.0, altitude=0.05), 2, 1)
    assert fixed.altitude == pytest.approx(0.4, rel=1e-15)
    assert all(t.max_range is None for t in fixed.threats)
    # drawn last: the same trial without them has the same sites, powers and endpoints
    plain = generate_scenario(_gen(threats=30, side=8.0), 2, 1)
    np.testing.assert_array_equal(plain.threat_arrays()[0], s.threat_arrays()[0])
    assert plain.altitude == 0.0


def test_length_price_drawn_or_fixed():
    prices = {generate_scenario(_gen(threats=3, length_price=[0.5, 2.0]), 1, t).length_price for t in range(10)}
    assert len(prices) == 10 and min(prices) >= 0.5 and max(prices) <= 2.0
    assert generate_scenario(_gen(threats=3, length_price=0.7), 1, 0).length_price == 0.7


def test_the_digest_sees_every_number():
    g = _gen(threats=6, side=5.0, no_fly={"count": 1})
    s = generate_scenario(g, 1, 0)
    base = scenario_digest(s)
    assert len(base) == 16 and base == scenario_digest(generate_scenario(g, 1, 0))
    from routeplan import Constraints, NoFlyZone, Threat

    t0 = s.threats[0]
    variants = [
        s.replace(threats=[Threat(t0.id, t0.position + [1e-9, 0], t0.power)] + list(s.threats[1:])),
        s.replace(threats=[Threat(t0.id, t0.position, t0.power * 2)] + list(s.threats[1:])),
        s.replace(threats=[Threat(t0.id, t0.position, t0.power, "passive")] + list(s.threats[1:])),
        s.replace(start=s.start + [0, 1e-9]),
        s.replace(goal=s.goal + [1e-9, 0]),
        s.replace(bounds=tuple(np.array(s.bounds) + [0, 0, 0, 1.0])),
        s.replace(no_fly=[NoFlyZone("Z0", s.no_fly[0].polygon + 1e-9)]),
        s.replace(constraints=Constraints(length_price=s.length_price + 1e-9)),
        s.replace(altitude=0.1),
        s.replace(threats=[Threat(t0.id, t0.position, t0.power, max_range=3.0)] + list(s.threats[1:])),
    ]
    digests = [scenario_digest(v) for v in variants]
    assert base not in digests and len(set(digests)) == len(digests)


# Trials drawn by this version, pinned: a study resumed or extended later must draw the
# same scenarios for the trials it already ran (its config hash cannot see a change of
# the generator's code). numpy guarantees the PCG64 bit stream; a numpy release that
# changed a Generator distribution's algorithm would move these (and be worth knowing).
PINNED = {
    "uniform": ({"threats": 12}, ["013800aa4bd1330b", "d135ea8a4cecb941", "169bdb8cc635ce8f"]),
    "clustered": ({"threats": {"min": 5, "max": 40, "scale": "log"},
                   "placement": {"kind": "clustered", "clusters": 2, "spread": 0.05},
                   "power": {"distribution": "uniform", "low": 0.5, "high": 3.0}},
                  ["d1c39a9dd1d1cb2f", "3a6d524f363317e4", "3ed2385901cddd13"]),
    "corridor": ({"threats": 16, "placement": {"kind": "corridor"},
                  "endpoints": {"placement": "edges", "clearance": 0.3}},  # sites redrawn near the goal
                 ["1e215a40deeedced", "d457e2d54e2aef64", "451c5f558fb259e2"]),
    "random_zones": ({"threats": 10, "endpoints": {"placement": "random"}, "no_fly": {"count": 2},
                      "passive_fraction": 0.3, "power": {"distribution": "lognormal"}, "length_price": [0.5, 2.0]},
                     ["15536c4ea88fb6d3", "980e893a61449fc8", "fd6d986d1d4e8e42"]),
    "world": ({"threats": 8, "altitude": [0.01, 0.03], "max_range": [0.1, 0.3], "side": 20},
              ["a7d84baf9b93af63", "969556ee89e1605f", "13409099ec45d5a2"]),
}


@pytest.mark.parametrize("name", list(PINNED))
def test_the_trials_of_a_study_stay_what_they_were(name):
    spec, digests = PINNED[name]
    g = _gen(**spec)
    assert [scenario_digest(generate_scenario(g, 2026, t)) for t in (0, 1, 7)] == digests


def test_cluster_centres_span_the_inner_field():
    g = _gen(threats=60, side=10.0, placement={"kind": "clustered", "clusters": 1, "spread": 1e-4},
             endpoints={"clearance": 0.0})
    centres = np.array([generate_scenario(g, 1, t).threat_arrays()[0].mean(axis=0) for t in range(150)])
    assert centres.min() >= 1.0 - 1e-3 and centres.max() <= 9.0 + 1e-3  # in [0.1, 0.9] sides
    assert centres.min() < 1.2 and centres.max() > 8.8
