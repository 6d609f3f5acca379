"""The roadmap of an edited threat field, from the last roadmap (in-flight replanning).

A replan after a threat appeared, went or moved needs the changed field's roadmap for
its candidate topologies (:func:`routeplan.planning.pipeline.candidates`): a third to a
half of a replan's critical path when it is built again (about 8, 20 and 100 ms at 20,
100 and 1000 threats), though most of it is known. :func:`edited_roadmap` derives it:

* **the weights** stay exact: an edge's exposure is a sum over the threats (the cost
  of Eqs. 3.1 and 4.1 is one integral per threat, Eq. 5.1 their sum), so each edge's new exposure is the
  old one less the exact exposure of the threats that went (or moved from there) plus
  that of the threats that came (or moved there), one kernel call on the edges against
  the edited threats only. Where a threat that went held more than half of an edge's
  exposure the difference would cancel digits: that edge is costed again against all
  threats. An edge that now runs through a threat is dropped, as the builder drops it;
* **the geometry** is the last roadmap's Voronoi diagram, edited where the threats
  changed. A threat that came gets its own cell (cut from the bounds by its bisectors
  with the nearest threats and sentinels): its sides are the new ridges between it and
  each neighbour, and each corner, which lies on the ridge of its two neighbours, is
  joined to both ends of that roadmap edge (measured on random fields: every corner
  found its ridge). The old ridges inside the cell stay, priced by the new weights.
  Where a threat went, its cell's vertices are joined to its position (the corridors
  straight through the gap that the merged cells' ridges would give). A vehicle that
  moved is joined to the vertices of the old diagram's cells about it (more of them
  than the builder joins the start to: :data:`START_CELLS`) and to the goal;
* **the screen's site pairs** follow the threats' new indices; a ridge of a threat that
  went keeps its other threat alone (as a threat-and-sentinel ridge does).

The result is a roadmap of the changed field whose every weight is exact, though not
the roadmap a fresh build would give (its sentinels are placed about the new start, the
merged cells of a removed threat are its own). The replan refines its candidates with
the warm seeds and the ways past each new threat, and is checked against fresh plans on
random and chained edits (``tests/test_replan.py``, ``tests/test_roadmap_edit.py``,
``benchmarks/replan_latency.py``). After :data:`REUSE_EDITS` edited threats the diagram
is rebuilt.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from ..core import farfield
from ..core.geometry import inside_bounds
from .roadmap import Roadmap, RoadmapEdges

__all__ = ["edited_roadmap", "threat_index", "REUSE_EDITS", "START_CELLS"]

REUSE_EDITS = 8
"""Threats added, removed or moved since its build after which a roadmap is built again."""

START_CELLS = 3
"""A moved start is joined to the cells of this many nearest generators and threats.

The diagram's sentinels were placed about the old start (the field's hull holds start
and goal), so a fresh build joins a moved start to cells the old diagram does not have
there. Joined as the builder joins it (its cell and its nearest threat's), 2 of 192
replans of chained edits with the vehicle moved ended 0.09 % and 1.6 % above the fresh
plan (its topology was not among the derived roadmap's candidates); joined to the cells
of its 3 nearest generators and 3 nearest threats, none did (the links are costed
exactly, and the search takes a link only where it is cheap)."""


def _can_edit(rm, old, new, far_field_tol):
    """Is ``rm`` (of scenario ``old``) one :func:`edited_roadmap` may derive ``new``'s from?"""
    return (rm is not None and rm.frame is not None and new.field.plain and new.field.terrain is None
            and not new.obstacles and not farfield.applies(new.field, far_field_tol)
            and not farfield.applies(old.field, far_field_tol)
            and np.array_equal(new.goal, old.goal) and tuple(new.bounds) == tuple(old.bounds)
            and new.length_price == old.length_price
            # the indices below are the threats' and the field's sites' alike
            and len(old.field) == len(old.threats) and len(new.field) == len(new.threats))


def edited_roadmap(rm, old, new, index, changed=(), far_field_tol=farfield.DEFAULT_TOLERANCE):
    """The roadmap of scenario ``new`` derived from ``rm``, the roadmap of ``old``; or None.

    Parameters
    ----------
    rm : Roadmap
        Of scenario ``old`` (built, or derived by this function).
    old, new : Scenario
        The scenarios before and after the edit (its start may differ).
    index : array_like of int, shape (N_old,)
        Each old threat's index in ``new``, −1 when it went (:func:`threat_index`).
    changed : sequence of int
        Old indices of the threats that are in ``new`` changed (moved, or another
        power or law). The threats of ``new`` that no old one maps to came.
    far_field_tol : float
        The builder's option: a field costed with the near/far split is built again.

    Returns
    -------
    Roadmap or None
        None when the roadmap must be built again: not a plain field without obstacles
        costed exactly, goal, bounds or length price changed, a field whose sites are
        not its threats one to one, or more than
        :data:`REUSE_EDITS` threats edited since the diagram was built.
    """
    if not _can_edit(rm, old, new, far_field_tol):
        return None
    index = np.asarray(index, dtype=np.int64).reshape(-1)
    changed = np.asarray(list(changed), dtype=np.int64)
    if len(index) != len(old.field) or np.any(index >= len(new.field)):
        return None
    kept = index[index >= 0]
    if len(np.unique(kept)) != len(kept):
        return None
    gone = np.union1d(np.flatnonzero(index < 0), changed)  # old indices whose old threat no longer counts
    came = np.union1d(np.setdiff1d(np.arange(len(new.field)), kept), index[changed])  # new indices that do
    edits = rm.frame.edits + len(gone) + len(came) - len(changed)
    if edits > REUSE_EDITS:
        return None
    pos = np.array(rm.positions, float)
    e = rm.edges
    uv, length = e.uv, e.length
    exposure = _reweighted(pos[uv[:, 0]], pos[uv[:, 1]], e.exposure, old.field, new.field, gone, came)
    sites = np.where(e.sites >= 0, index[np.maximum(e.sites, 0)], -1)
    swap = (sites[:, 0] < 0) & (sites[:, 1] >= 0)
    sites[swap] = sites[swap][:, ::-1]
    keep = np.ones(len(uv), bool)
    start = rm.start
    links = []  # new edges (u, v, site i, site j) between node ids, costed below
    if not np.array_equal(new.start, pos[rm.start]):  # the vehicle moved: a new start node
        keep &= (uv[:, 0] != rm.start) & (uv[:, 1] != rm.start)
        start, pos = _join_start(rm, new, pos, links)
    for r in gone.tolist():  # the corridors through the gap each threat that went leaves
        p = old.field.sites[r]
        if not inside_bounds(p[None], new.bounds):
            continue
        ring = np.unique(uv[(e.sites == r).any(axis=1)])
        if len(ring):
            pos = np.vstack([pos, p])
            links += [(len(pos) - 1, int(q), -1, -1) for q in ring.tolist()]
    for q in came.tolist():  # the cell of each threat that came, joined to the ridges it cuts
        pos = _join_cell(rm.frame, new, q, pos, uv[keep], sites[keep], links)
    uv, sites, exposure, length = _with_links((uv[keep], sites[keep], exposure[keep], length[keep]), links, pos,
                                              new.field)
    ok = np.isfinite(exposure)
    price = new.length_price
    edges = RoadmapEdges(uv[ok], (exposure + price * length)[ok], length[ok], exposure[ok], sites[ok])
    info = dataclasses.replace(rm.info, nodes=len(pos), edges=len(edges.uv)) if rm.info is not None else None
    return Roadmap(pos, start, rm.goal, price, edges, info=info, frame=dataclasses.replace(rm.frame, edits=edits))


def _reweighted(a, b, exposure, old_field, new_field, gone, came):
    """The exposures of edges ``a → b`` in ``new_field`` from theirs in ``old_field``: less
    the old threats ``gone``, plus the new threats ``came`` (each edge whose exposure
    those that went held more than half of costed again against all threats)."""
    exposure = np.array(exposure, float)
    again = np.zeros(len(a), bool)
    if len(gone):
        less = old_field.take(gone).segment_exposure(a, b)
        again = ~(less <= 0.5 * exposure)  # most of the edge's exposure was theirs: cost it again
        exposure = exposure - less
    if len(came):
        exposure = exposure + new_field.take(came).segment_exposure(a, b)
    if again.any():
        exposure[again] = new_field.segment_exposure(a[again], b[again])
    return exposure


def _with_links(arrays, links, pos, field):
    """``(uv, sites, exposure, length)`` with the new edges ``links`` (u, v, i, j)
    appended, each once, costed exactly in ``field``."""
    uv, sites, exposure, length = arrays
    if not links:
        return uv, sites, exposure, length
    lk = np.array(links, dtype=np.int64)
    lk[:, :2] = np.sort(lk[:, :2], axis=1)
    lk = lk[lk[:, 0] != lk[:, 1]]
    _, first = np.unique(lk[:, :2], axis=0, return_index=True)
    lk = lk[np.sort(first)]
    la, lb = pos[lk[:, 0]], pos[lk[:, 1]]
    return (np.vstack([uv, lk[:, :2]]), np.vstack([sites, lk[:, 2:]]),
            np.concatenate([exposure, field.segment_exposure(la, lb)]), np.concatenate([length, np.hypot(*(lb - la).T)]))


def threat_index(old, new):
    """``(index, changed)`` of an edit from scenario ``old`` to ``new``, by threat id: each
    old threat's index in ``new`` (−1 when no threat of ``new`` has its id), and the old
    indices whose threat is there with another position, power or law. Two threats on
    one position are merged into one of a new id (:class:`routeplan.model.Scenario`):
    the old one then went, the merged one came."""
    where = {t.id: j for j, t in enumerate(new.threats)}
    index = np.array([where.get(t.id, -1) for t in old.threats], dtype=np.int64)
    changed = []
    if len(old.field) == len(old.threats) and len(new.field) == len(new.threats):
        a, b = old.field, new.field
        kept = np.flatnonzero(index >= 0)
        j = index[kept]
        same = ((a.sites[kept] == b.sites[j]).all(axis=1) & (a.powers[kept] == b.powers[j])
                & (a.laws[kept] == b.laws[j]))
        changed = kept[~same].tolist()
    return index, changed


def _join_start(rm, new, pos, links):
    """A node at ``new.start`` joined to the vertices of the diagram's cells about it (those
    of its :data:`START_CELLS` nearest generators and threats) and to the goal; existing
    nodes within the node tolerance are reused. Returns (start id, positions)."""
    fr = rm.frame
    cells = fr.cells_about(np.asarray(new.start, float) - fr.centre, START_CELLS)
    xmin, ymin, xmax, ymax = new.bounds
    corners = np.clip(np.vstack(cells) + fr.centre, [xmin, ymin], [xmax, ymax])
    dist, near = cKDTree(pos).query(corners)
    pos = np.vstack([pos, [new.start]])
    s = len(pos) - 1
    fresh = []
    for q, d, k in zip(corners, dist.tolist(), near.tolist()):
        if d <= fr.tol:
            links.append((s, k, -1, -1))
        elif all(float(np.hypot(*(q - f))) > fr.tol for f in fresh):  # a vertex of both cells once
            fresh.append(q)
    if fresh:
        first = len(pos)
        pos = np.vstack([pos, fresh])
        links += [(s, first + i, -1, -1) for i in range(len(fresh))]
    links.append((s, rm.goal, -1, -1))
    return s, pos


_BOX = -2
"""The label of a cell's side on the bounds."""


def _clip(poly, labels, q, g, label):
    """Convex polygon ``poly`` (K, 2), side k from vertex k to k + 1 labelled
    ``labels[k]``, cut to the half-plane of the points nearer ``q`` than ``g``; the new
    side on their bisector is labelled ``label``."""
    n = g - q
    c = 0.5 * float(n @ (g + q))
    f = poly @ n - c  # <= 0: nearer q
    out, lab = [], []
    k_n = len(poly)
    for k in range(k_n):
        p, r = poly[k], poly[(k + 1) % k_n]
        fp, fr_ = f[k], f[(k + 1) % k_n]
        if fp <= 0.0:
            out.append(p)
            lab.append(labels[k])
            if fr_ > 0.0:
                out.append(p + (fp / (fp - fr_)) * (r - p))
                lab.append(label)
        elif fr_ <= 0.0:
            out.append(p + (fp / (fp - fr_)) * (r - p))
            lab.append(labels[k])
    return np.array(out).reshape(-1, 2), lab


def _cell(q, gens, labels, bounds):
    """The Voronoi cell of point ``q`` among generators ``gens`` (M, 2) within ``bounds``:
    its vertices and the label of each side (the generator across it, or :data:`_BOX`)."""
    xmin, ymin, xmax, ymax = bounds
    poly = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float)
    side = [_BOX] * 4
    d = np.hypot(*(gens - q).T)
    for j in np.argsort(d, kind="stable").tolist():
        if len(poly) == 0 or d[j] > 2.0 * float(np.max(np.hypot(*(poly - q).T))):
            break  # no farther generator can cut the cell
        if d[j] == 0.0:
            continue
        poly, side = _clip(poly, side, q, gens[j], labels[j])
    return poly, side


def _join_cell(fr, new, q, pos, uv, sites, links):
    """The cell of new threat ``q`` (among the other threats and the diagram's sentinels)
    as a ring of edges between ``q`` and each neighbour, each corner joined to both ends
    of the ridge it lies on (the ridge of its two neighbours; its two nearest nodes where
    no such ridge is found). Returns the positions with the corners appended."""
    sites_now = new.field.sites
    sentinels = fr.vor.points[fr.n_real:] + fr.centre
    gens = np.vstack([np.delete(sites_now, q, axis=0), sentinels])
    labels = [j for j in range(len(sites_now)) if j != q] + [-1] * len(sentinels)
    poly, side = _cell(np.asarray(sites_now[q], float), gens, labels, new.bounds)
    k_n = len(poly)
    if k_n < 3:
        return pos
    # the edges that can hold a corner: those that come within the cell's reach of q
    qq = np.asarray(sites_now[q], float)
    a, b = pos[uv[:, 0]], pos[uv[:, 1]]
    v = b - a
    t = np.clip(np.einsum("ij,ij->i", qq - a, v) / np.maximum(np.einsum("ij,ij->i", v, v), 1e-300), 0.0, 1.0)
    reach = float(np.max(np.hypot(*(poly - qq).T))) + 1e3 * fr.tol
    near = np.flatnonzero(np.hypot(*(a + t[:, None] * v - qq).T) <= reach)
    uv, sites = uv[near], sites[near]
    first = len(pos)
    pos = np.vstack([pos, poly])
    tree = None
    for k in range(k_n):
        a, b = first + k, first + (k + 1) % k_n
        lab = side[k]
        links.append((a, b, q, lab) if lab >= 0 else (a, b, q, -1) if lab == -1 else (a, b, -1, -1))
        before, after = side[k - 1], lab  # the corner k lies between sides k - 1 and k
        ends = _ridge_ends(poly[k], before, after, pos, uv, sites, fr.tol)
        if ends is None:
            if tree is None:
                tree = cKDTree(pos[:first])
            ends = np.atleast_1d(tree.query(poly[k], k=min(2, first))[1]).tolist()
        links += [(a, int(v), -1, -1) for v in ends]
    return pos


def _ridge_ends(pt, i, j, pos, uv, sites, tol):
    """Both ends of the edge through ``pt`` on the ridge between the generators of labels
    ``i`` and ``j`` (threat indices; −1 a sentinel, :data:`_BOX` the bounds: an edge of
    no threat pair there), or None when no edge passes within ``1e3 · tol``."""
    i, j = (i, j) if i >= j else (j, i)  # a threat first
    if j == _BOX:  # on the bounds: their boundary's edges
        rows = np.flatnonzero(sites[:, 0] < 0)
    elif j >= 0:
        rows = np.flatnonzero(((sites[:, 0] == i) & (sites[:, 1] == j)) | ((sites[:, 0] == j) & (sites[:, 1] == i)))
    elif i >= 0:
        rows = np.flatnonzero((sites[:, 0] == i) & (sites[:, 1] < 0))
    else:
        rows = np.flatnonzero(sites[:, 0] < 0)
    if rows.size == 0:
        return None
    a, b = pos[uv[rows, 0]], pos[uv[rows, 1]]
    v = b - a
    vv = np.einsum("ij,ij->i", v, v)
    t = np.clip(np.einsum("ij,ij->i", pt - a, v) / np.maximum(vv, 1e-300), 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * v - pt).T)
    k = int(np.argmin(d))
    if not d[k] <= 1e3 * tol:
        return None
    return [int(uv[rows[k], 0]), int(uv[rows[k], 1])]
