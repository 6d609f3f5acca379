"""Terrain masking: the exact line-of-sight test, viewsheds, visible pieces and their
exposure, the loader, and planning that uses the shadows."""

import math
from pathlib import Path

import numpy as np
import pytest

from routeplan import Scenario, Threat, load_scenario, loads_scenario, plan
from routeplan.core.field import ThreatField
from routeplan.core.terrain import Terrain
from routeplan.errors import InputError, ScenarioError

from .conftest import reference_field_exposure

ROOT = Path(__file__).resolve().parent.parent


def _ridge(zr=1.0, d1=2.0, step=0.05, resolution=None):
    """A straight crest along x = d1 (height zr, falling linearly to 0 over one cell)."""
    x = np.arange(-1.0, 6.0 + step / 2, step)
    y = np.arange(-3.0, 3.0 + step / 2, step)
    prof = np.clip(zr * (1.0 - np.abs(x - d1) / step), 0.0, None)
    return Terrain(x, y, np.tile(prof, (len(y), 1)), resolution=resolution)


def _brute_sees(terrain, site, p, altitude, per_cell=40):
    n = int(math.hypot(p[0] - site[0], p[1] - site[1]) / (terrain.spacing / per_cell)) + 2
    t = np.linspace(0.0, 1.0, n)[1:-1]
    g = terrain.height(np.column_stack([site[0] + t * (p[0] - site[0]), site[1] + t * (p[1] - site[1])]))
    return not np.any(g >= site[2] + t * (altitude - site[2]))


def test_the_line_of_sight_test_is_exact_on_the_bilinear_ground():
    """Against dense sampling of the line (40 samples per cell) on a random DEM."""
    rng = np.random.default_rng(31)
    x = np.linspace(0.0, 10.0, 41)
    z = rng.uniform(0.0, 1.0, (41, 41))
    terrain = Terrain(x, x, z)
    site = (5.0, 5.0, float(terrain.height(np.array([5.0, 5.0]))) + 0.05)
    pts = rng.uniform(-2.0, 12.0, (300, 2))
    got = terrain.sees(site, pts, 1.2)
    want = np.array([_brute_sees(terrain, site, p, 1.2) for p in pts])
    assert np.array_equal(got, want)
    assert 0.05 < got.mean() < 0.95


def test_a_crest_casts_the_shadow_of_similar_triangles():
    """Site at height zs, crest zr at distance d1, route at H: the route is hidden beyond
    X* = d1 (H − zs) / (zr − zs); the boundary is found to the terrain's resolution."""
    zs, zr, d1, big = 0.2, 1.0, 2.0, 1.5
    terrain = _ridge(zr, d1)
    x_star = d1 * (big - zs) / (zr - zs)
    view = terrain.viewshed((0.0, 0.0, zs), big)
    for y in (0.0, 0.7, -1.3):
        e, s0, s1 = view.pieces(np.array([[0.5, y]]), np.array([[5.5, y]]))
        assert len(e) == 1 and s0[0] == 0.0
        boundary = 0.5 + 5.0 * s1[0]
        assert abs(boundary - x_star) <= 2 * terrain.resolution


def test_the_viewshed_raster_never_contradicts_the_exact_test_where_it_is_sure():
    scn = load_scenario(ROOT / "scenarios" / "sam_sites_terrain.yaml")
    fld = scn.field
    rng = np.random.default_rng(32)
    xmin, ymin, xmax, ymax = scn.bounds
    pts = np.column_stack([rng.uniform(xmin, xmax, 2000), rng.uniform(ymin, ymax, 2000)])
    for j in range(len(fld)):
        view = fld.viewshed(j)
        exact = scn.terrain.sees(view.site, pts, scn.altitude)
        sure = ~view.uncertain(pts)
        wrong = int((view.lookup(pts)[sure] != exact[sure]).sum())
        # a shadow sliver narrower than the raster can hide between its nodes: measured
        # 1 point in 6000 here; such a sliver is then missed on a segment (docs/real_world.md)
        assert wrong <= 2, wrong
        assert 0.0 < exact.mean() < 1.0


def _masked_field(radar=True, resolution=None):
    terrain = _ridge(resolution=resolution)
    return ThreatField([[0.0, 0.0]], [1.0], [4 if radar else 2], [1.3], None, [4.0], terrain, 1.5)


def _brute_visible(terrain, site, altitude, pa, pb, n=2000):
    """Visible intervals of a segment by the exact test alone: n samples, each change
    bisected to 1e-13 (independent of the viewsheds)."""
    s = np.linspace(0.0, 1.0, n)
    seen = terrain.sees(site, pa + s[:, None] * (pb - pa), altitude)
    marks = []
    for i in np.flatnonzero(seen[1:] != seen[:-1]):
        lo, hi = s[i], s[i + 1]
        while hi - lo > 1e-13:
            mid = 0.5 * (lo + hi)
            if terrain.sees(site, (pa + mid * (pb - pa))[None], altitude)[0] == seen[i]:
                lo = mid
            else:
                hi = mid
        marks.append(0.5 * (lo + hi))
    edges, state, out = [0.0] + marks + [1.0], bool(seen[0]), []
    for m0, m1 in zip(edges[:-1], edges[1:]):
        if state:
            out.append((m0, m1))
        state = not state
    return out


def test_masked_segments_match_quadrature_over_their_visible_pieces():
    """Each segment's masked exposure against 40-digit quadrature over the visible pieces
    found by the exact test alone (the boundaries agree to the terrain's resolution)."""
    fld = _masked_field()
    rng = np.random.default_rng(33)
    a = np.column_stack([rng.uniform(-0.5, 5.5, 30), rng.uniform(-2.5, 2.5, 30)])
    b = np.column_stack([rng.uniform(-0.5, 5.5, 30), rng.uniform(-2.5, 2.5, 30)])
    got = fld.segment_exposure(a, b)
    site = (0.0, 0.0, 0.2)
    worst = 0.0
    for pa, pb, g in zip(a, b, got):
        want = 0.0
        for lo, hi in _brute_visible(fld.terrain, site, 1.5, pa, pb):
            qa, qb = pa + lo * (pb - pa), pa + hi * (pb - pa)
            want += float(reference_field_exposure(qa, qb, (0.0, 0.0), 4, 1.3, 0.0, 4.0))
        # a boundary located to resolution r moves the value by at most r times the density there
        bound = 2 * fld.terrain.resolution * float(fld.without_terrain().density(np.vstack([pa, pb])).max())
        assert abs(g - want) <= 1e-12 * want + 4 * bound
        worst = max(worst, abs(g - want) / max(want, 1e-300))
    assert worst < 1e-4


def test_masked_gradients_follow_the_shadow_edge():
    """Central differences of the masked exposure (boundaries re-found each time, to
    1e-11 so that they do not blur the differences) against the gradient, whose
    shadow-edge ends move along the edge's normal (located again on two nearby lines)."""
    fld = _masked_field(resolution=1e-11)
    rng = np.random.default_rng(34)
    a = np.column_stack([rng.uniform(0.3, 2.5, 12), rng.uniform(-2.0, 2.0, 12)])
    b = np.column_stack([rng.uniform(3.5, 5.5, 12), rng.uniform(-2.0, 2.0, 12)])
    _, ga, gb = fld.segment_exposure_grad(a, b)
    h = 1e-5
    scale = np.maximum(np.abs(ga).max(axis=1), np.abs(gb).max(axis=1))
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        num_a = (fld.segment_exposure(a + e, b) - fld.segment_exposure(a - e, b)) / (2 * h)
        num_b = (fld.segment_exposure(a, b + e) - fld.segment_exposure(a, b - e)) / (2 * h)
        assert np.all(np.abs(num_a - ga[:, k]) <= 3e-5 * scale)
        assert np.all(np.abs(num_b - gb[:, k]) <= 3e-5 * scale)


def test_the_terrain_example_plans_through_the_shadows():
    """The masked plan's true (masked) cost beats the route planned without the terrain,
    and its reported exposure is what sampling the exact visibility integrates to."""
    scn = load_scenario(ROOT / "scenarios" / "sam_sites_terrain.yaml")
    masked = plan(scn)
    blind = plan(scn.replace(terrain=None))
    blind_true = scn.field.route_exposure(blind.waypoints) + scn.length_price * blind.length
    assert masked.objective < blind_true
    assert masked.objective == pytest.approx(scn.field.route_exposure(masked.waypoints)
                                             + scn.length_price * masked.length, rel=1e-12)
    assert masked.to_dict()["terrain"]["resolution"] == scn.terrain.resolution


GEO = """\
version: 2
units: km
altitude: 1.15
terrain: {file: "matplotlib:jacksboro_fault_dem.npz", mast: 0.02}
threats:
  - {id: S, position: {lat: 36.53, lon: -84.14}, max_range: 14}
start: {lat: 36.455, lon: -84.40}
goal: {lat: 36.725, lon: -84.20}
"""


def test_threats_stand_on_the_ground_plus_the_mast():
    scn = loads_scenario(GEO, "t.yaml")
    ground = float(scn.terrain.height(scn.threats[0].position))
    assert scn.threats[0].elevation == pytest.approx(ground + 0.02, abs=1e-12)
    assert 0.2 < ground < 1.1  # km: the DEM's metres were converted


@pytest.mark.parametrize("text, where, what", [
    (GEO.replace("altitude: 1.15", "altitude: 0.9"), "t.yaml:3:", "does not clear the highest ground"),
    (GEO.replace("matplotlib:jacksboro_fault_dem.npz", "nowhere.npz"), "t.yaml:4:", "no such DEM file"),
    (GEO.replace("matplotlib:jacksboro_fault_dem.npz", "dem.png"), "t.yaml:4:", "no such DEM file"),
    (GEO.replace("version: 2", "version: 1"), "t.yaml:4:", "terrain needs schema version 2"),
], ids=["altitude", "missing", "suffix", "version"])
def test_bad_terrain_input_names_its_field(text, where, what):
    with pytest.raises(ScenarioError) as err:
        loads_scenario(text, "t.yaml")
    assert any(line.startswith(where) and what in line for line in str(err.value).splitlines()), str(err.value)


def test_a_dem_needs_a_geographic_scenario():
    with pytest.raises(ScenarioError, match="a DEM is geographic"):
        loads_scenario("version: 2\naltitude: 2\nterrain: {file: 'matplotlib:jacksboro_fault_dem.npz'}\n"
                       "threats: [{id: S, position: [0, 0]}]\nstart: [-1, 1]\ngoal: [1, 1]\n", "t.yaml")


def test_the_python_api_refuses_an_altitude_into_the_ground():
    terrain = _ridge()
    with pytest.raises(InputError, match="does not clear the highest ground"):
        Scenario([Threat("S", (0.0, 0.0), elevation=0.2)], (-0.5, 1.0), (5.0, 1.0), altitude=0.9, terrain=terrain)


def test_a_geotiff_dem_reads_as_the_same_ground(tmp_path):
    rasterio = pytest.importorskip("rasterio", reason="GeoTIFF DEMs need the [terrain] extra (rasterio)")
    from affine import Affine  # rasterio's own dependency
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        z = d["elevation"].astype("float32")
        west, north = float(d["xmin"]), float(d["ymin"])
        sx = (float(d["xmax"]) - west) / (z.shape[1] - 1)  # the npz reader's node spacing
        sy = (north - float(d["ymax"])) / (z.shape[0] - 1)
    tif = tmp_path / "dem.tif"
    # pixel centres at the npz's nodes: the origin is half a pixel north-west of the first
    # (rasterio's from_origin, built directly: its own product warns of a deprecation)
    origin = Affine(sx, 0.0, west - sx / 2, 0.0, -sy, north + sy / 2)
    with rasterio.open(tif, "w", driver="GTiff", height=z.shape[0], width=z.shape[1], count=1, dtype="float32",
                       crs="EPSG:4326", transform=origin) as ds:
        ds.write(z, 1)
    scn = loads_scenario(GEO.replace("matplotlib:jacksboro_fault_dem.npz", str(tif)), "t.yaml")
    ref = loads_scenario(GEO, "t.yaml")
    inner = (slice(5, -5), slice(5, -5))
    assert np.allclose(scn.terrain.z[inner], ref.terrain.z[inner], rtol=0, atol=2e-3)  # km


@pytest.mark.parametrize("method", ["straight", "grid", "fmm"])
def test_baselines_on_the_terrain_example_report_the_exact_masked_cost(method):
    """(The bundled scenario is left out of the generic parametrisations for its cost.)"""
    if method == "fmm":
        pytest.importorskip("skfmm", reason="the fmm baseline needs the [fmm] extra")
    scn = load_scenario(ROOT / "scenarios" / "sam_sites_terrain.yaml")
    res = plan(scn, method, **({"polish": False} if method == "fmm" else {}))
    assert res.objective == pytest.approx(scn.field.route_exposure(res.waypoints) + scn.length_price * res.length,
                                          rel=1e-12)


def test_a_masked_threat_of_unlimited_range_counts_wherever_it_sees():
    """Terrain masks sites without a range too: the segment's visible part, whole pieces."""
    terrain = _ridge()
    fld = ThreatField([[0.0, 0.0]], [1.0], [2], [1.3], None, None, terrain, 1.5)
    a, b = np.array([[0.5, 0.2]]), np.array([[5.5, 0.2]])
    (piece,) = _brute_visible(terrain, (0.0, 0.0, 0.2), 1.5, a[0], b[0])
    qa, qb = a[0] + piece[0] * (b[0] - a[0]), a[0] + piece[1] * (b[0] - a[0])
    want = float(reference_field_exposure(qa, qb, (0.0, 0.0), 2, 1.3))
    assert fld.segment_exposure(a, b)[0] == pytest.approx(want, rel=1e-9)
    assert 0.0 < want < float(reference_field_exposure(a[0], b[0], (0.0, 0.0), 2, 1.3))
