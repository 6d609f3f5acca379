"""The interactive HTML map: self-contained and offline, its data the plan's exact
numbers, and it runs in a real headless browser without console errors."""

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from routeplan import compare, load_scenario, plan
from routeplan.htmlmap import plan_html, write_html
from routeplan.io.export import cumulative_profile

from .conftest import coloured_pixels

ROOT = Path(__file__).resolve().parent.parent


def _data(page):
    m = re.search(r'<script type="application/json" id="plan-data">(.*?)</script>', page, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


@pytest.fixture(scope="module")
def planned():
    scn = load_scenario(ROOT / "scenarios" / "no_fly_corridor.yaml")
    return scn, plan(scn, keep_details=True)


def test_the_page_is_self_contained_and_offline(planned):
    scn, res = planned
    page = plan_html(scn, res)
    assert "<link" not in page and "@import" not in page
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    assert not re.search(r"url\(\s*['\"]?https?:", page)
    # the only absolute URL is the SVG namespace name, which is never fetched
    assert set(re.findall(r"https?://[^\s'\"`]+", page)) <= {"http://www.w3.org/2000/svg"}


def test_the_page_carries_the_plans_exact_numbers(planned):
    scn, res = planned
    data = _data(plan_html(scn, res))
    (route,) = data["routes"]
    length, exposure = cumulative_profile(res, scn)
    assert np.allclose(route["points"], res.waypoints, rtol=0, atol=0)
    assert route["exposure"] == list(exposure) and route["exposure"][-1] == pytest.approx(res.exposure, rel=1e-12)
    assert route["length"][-1] == pytest.approx(res.length, rel=1e-12)
    assert data["per_threat"] == res.per_threat_exposure
    assert len(data["candidates"]) == len(res.details.candidates) >= 2
    assert [z["id"] for z in data["zones"]] == [z.id for z in scn.no_fly]


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no Chromium on this machine (Debian: apt-get install chromium): the browser test needs one")


def _browse(page, tmp_path, *extra):
    profile = tmp_path / "profile"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=4000",
           "--window-size=1200,800", *extra, page.as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_the_map_runs_in_headless_chromium_without_console_errors(tmp_path):
    scn = load_scenario(ROOT / "scenarios" / "random_field_20.yaml")
    found = [(c.method, c.result) for c in compare(scn, ["refined", "grid", "straight"]) if c.ok]
    page = write_html(scn, found, tmp_path / "compare.html")
    run = _browse(page, tmp_path, "--dump-dom")
    assert run.returncode == 0, run.stderr[-2000:]
    dom = run.stdout
    for k in range(len(found)):
        assert f'id="route-{k}"' in dom  # drawn by the page's own script
    assert 'id="bars"' in dom and 'id="toggle-field"' in dom
    console = [line for line in run.stderr.splitlines() if ":CONSOLE" in line]
    assert not console, console
    shot = tmp_path / "compare.png"
    run = _browse(page, tmp_path, f"--screenshot={shot}")
    assert run.returncode == 0
    assert coloured_pixels(shot) > 2000  # the routes and the field drawn in colour, not a blank page
