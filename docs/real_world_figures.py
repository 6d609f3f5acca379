"""Figures of real-world scenarios under docs/real_world/ (run from the repository root):
the terrain example's radar shadows and the route that uses them, and its interactive
HTML map (written, then photographed by headless Chromium when there is one)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LightSource  # noqa: E402

from routeplan import load_scenario, plan  # noqa: E402

OUT = Path("docs/real_world")


def terrain_shadows():
    scn = load_scenario("scenarios/sam_sites_terrain.yaml")
    masked = plan(scn)
    blind = plan(scn.replace(terrain=None))
    blind_true = scn.field.route_exposure(blind.waypoints) + scn.length_price * blind.length
    t = scn.terrain
    xmin, ymin, xmax, ymax = t.extent
    pad = 4.0
    xs = np.linspace(xmin - pad, xmax + pad, 360)
    ys = np.linspace(ymin - pad, ymax + pad, 380)
    gx, gy = np.meshgrid(xs, ys)
    rate = scn.field.density(np.stack([gx, gy], axis=-1))  # each site only where it sees the point
    fig, ax = plt.subplots(figsize=(8.2, 7.6))
    shade = LightSource(azdeg=315, altdeg=40).hillshade(np.nan_to_num(t.z, nan=np.nanmin(t.z)),
                                                          vert_exag=15, dx=t.spacing, dy=t.spacing)
    ax.imshow(shade, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="gray", alpha=0.9)
    with np.errstate(divide="ignore"):
        logr = np.log10(rate)
    top = np.nanpercentile(logr[np.isfinite(logr)], 99.5)
    img = ax.imshow(np.ma.masked_less(np.clip(logr, top - 6, top), top - 6), origin="lower",
                    extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="magma_r", alpha=0.55)
    fig.colorbar(img, ax=ax, shrink=0.8, label="log10 detection hazard rate at 1.15 km (per km)")
    for thr in scn.threats:
        x, y = thr.position
        ax.plot(x, y, "^", color="#d62728", ms=9, mec="white")
        ax.annotate(thr.id, (x, y), xytext=(5, 5), textcoords="offset points", fontsize=9, color="#d62728")
        ring = np.sqrt(thr.max_range**2 - (scn.altitude - thr.elevation) ** 2)
        a = np.linspace(0, 2 * np.pi, 200)
        ax.plot(x + ring * np.cos(a), y + ring * np.sin(a), ":", color="#d62728", lw=1)
    ax.plot(*blind.waypoints.T, color="#1f77b4", lw=2,
            label=f"planned without terrain: true cost {blind_true:.4f}")
    ax.plot(*masked.waypoints.T, color="#2ca02c", lw=2.5,
            label=f"planned with terrain masking: cost {masked.objective:.4f}")
    ax.plot(*scn.start, "ko")
    ax.plot(*scn.goal, "k*", ms=12)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    ax.set_title("Radar shadows of the Jacksboro fault DEM (matplotlib sample data)\n"
                 "hazard + 0.002 × length; each site counts only where it sees the route")
    ax.legend(loc="lower right", fontsize=9)
    OUT.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(OUT / "terrain_shadows.png", dpi=100)
    plt.close(fig)
    return masked.objective, blind_true


def html_map():
    """docs/real_world/sam_sites_terrain.html and its screenshot."""
    import shutil
    import subprocess
    import tempfile

    from routeplan.htmlmap import write_html

    scn = load_scenario("scenarios/sam_sites_terrain.yaml")
    res = plan(scn, keep_details=True)
    OUT.mkdir(parents=True, exist_ok=True)
    page = write_html(scn, res, OUT / "sam_sites_terrain.html")
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        return "no Chromium: screenshot not taken"
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                        "--disable-background-networking", "--disable-component-update", "--disable-sync",
                        f"--user-data-dir={profile}", "--virtual-time-budget=4000", "--window-size=1200,800",
                        f"--screenshot={(OUT / 'html_map.png').resolve()}", page.resolve().as_uri()],
                       check=True, capture_output=True, timeout=120)
    return f"wrote {OUT / 'html_map.png'}"


if __name__ == "__main__":
    print("terrain: masked plan %.6g, unmasked route's masked cost %.6g" % terrain_shadows())
    print(html_map())
