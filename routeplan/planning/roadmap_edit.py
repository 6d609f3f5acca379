"""The roadmap of an edited threat field, from the last roadmap (in-flight replanning).

A replan after a threat appeared, went or moved needs the changed field's roadmap for
its candidate topologies (:func:`routeplan.planning.pipeline.candidates`): a third to a
half of a replan's critical path when it is built again (about 8, 20 and 100 ms at 20,
100 and 1000 threats), though most of it is known. :func:`edited_roadmap` derives it:

* **the weights** stay exact: an edge's exposure is a sum over the threats (the
  integral of Eq. 2.1 is additive in its sources), so each edge's new exposure is the
  old one less the exact exposure of the threats that went (or moved from there) plus
  that of the threats that came (or moved there), one kernel call on the edges against
  the edited threats only. Where a threat that went held more than half of an edge's
  exposure the difference would cancel digits: that edge is costed again against all
  threats. An edge that now runs through a threat is dropped, as the builder drops it;
* **the geometry** is the last roadmap's Voronoi diagram. It still has a corridor on
  each side of a threat that came (the threat lies in some old cell, whose ridges pass
  it on both sides), priced by the new weights; where a threat went, its cell's
  vertices are joined to its position (the corridors straight through the gap that the
  merged cells' ridges would give). A vehicle that moved is joined, as the builder
  joins the start, to the vertices of the old diagram's cells about it and to the goal;
* **the screen's site pairs** follow the threats' new indices; a ridge of a threat that
  went keeps its other threat alone (as a threat-and-sentinel ridge does).

The result is a roadmap of the changed field whose every weight is exact, though not
the roadmap a fresh build would give (the fresh one has the new cells' ridges): the
replan refines its candidates with the warm seeds and the ways past each new threat,
and is checked against fresh plans on random edits (``tests/test_replan.py``,
``benchmarks/replan_latency.py``). After :data:`REUSE_EDITS` edited threats the
diagram is rebuilt.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from ..core import farfield
from .roadmap import Roadmap, RoadmapEdges

__all__ = ["edited_roadmap", "REUSE_EDITS"]

REUSE_EDITS = 8
"""Threats added, removed or moved since its build after which a roadmap is built again."""


def _can_edit(rm, old, new, far_field_tol):
    """Is ``rm`` (of scenario ``old``) one :func:`edited_roadmap` may derive ``new``'s from?"""
    return (rm is not None and rm.frame is not None and new.field.plain and new.field.terrain is None
            and not new.obstacles and not farfield.applies(new.field, far_field_tol)
            and not farfield.applies(old.field, far_field_tol)
            and np.array_equal(new.goal, old.goal) and tuple(new.bounds) == tuple(old.bounds)
            and new.length_price == old.length_price)


def edited_roadmap(rm, old, new, index, moved=(), far_field_tol=farfield.DEFAULT_TOLERANCE):
    """The roadmap of scenario ``new`` derived from ``rm``, the roadmap of ``old``; or None.

    Parameters
    ----------
    rm : Roadmap
        Of scenario ``old`` (built, or derived by this function).
    old, new : Scenario
        ``new``'s threats are ``old``'s in order without those that went, then those
        that came (:meth:`routeplan.replan.Planner.edited`); its start may differ.
    index : array_like of int, shape (N_old,)
        Each old threat's index in ``new``, −1 when it went.
    moved : sequence of int
        Old indices of the threats that are in ``new`` at another position.
    far_field_tol : float
        The builder's option: a field costed with the near/far split is built again.

    Returns
    -------
    Roadmap or None
        None when the roadmap must be built again: not a plain field without obstacles
        costed exactly, goal, bounds or length price changed, or more than
        :data:`REUSE_EDITS` threats edited since the diagram was built.
    """
    if not _can_edit(rm, old, new, far_field_tol):
        return None
    index = np.asarray(index, dtype=np.int64).reshape(-1)
    moved = np.asarray(list(moved), dtype=np.int64)
    gone = np.union1d(np.flatnonzero(index < 0), moved)  # old indices whose old position no longer counts
    kept = int((index >= 0).sum())
    came = np.union1d(index[moved], np.arange(kept, len(new.field))) if len(moved) else np.arange(kept, len(new.field))
    edits = rm.frame.edits + len(gone) + len(came) - len(moved)
    if edits > REUSE_EDITS or len(index) != len(old.field) or kept > len(new.field):
        return None
    pos = np.array(rm.positions, float)
    e = rm.edges
    uv, length = e.uv, e.length
    a, b = pos[uv[:, 0]], pos[uv[:, 1]]
    exposure = np.array(e.exposure, float)
    again = np.zeros(len(uv), bool)
    if len(gone):
        less = old.field.take(gone).segment_exposure(a, b)
        again = ~(less <= 0.5 * exposure)  # most of the edge's exposure was theirs: cost it again
        exposure = exposure - less
    if len(came):
        exposure = exposure + new.field.take(came).segment_exposure(a, b)
    if again.any():
        exposure[again] = new.field.segment_exposure(a[again], b[again])
    sites = np.where(e.sites >= 0, index[np.maximum(e.sites, 0)], -1)
    swap = (sites[:, 0] < 0) & (sites[:, 1] >= 0)
    sites[swap] = sites[swap][:, ::-1]
    keep = np.ones(len(uv), bool)
    start = rm.start
    links = []  # new edges (u, v) between node ids, costed below
    if not np.array_equal(new.start, pos[rm.start]):  # the vehicle moved: a new start node
        keep &= (uv[:, 0] != rm.start) & (uv[:, 1] != rm.start)
        start, pos = _join_start(rm, new, pos, links)
    for r in gone.tolist():  # the corridors through the gap each threat that went leaves
        p = old.field.sites[r]
        if not _inside(p, new.bounds):
            continue
        ring = np.unique(uv[(e.sites == r).any(axis=1)])
        if len(ring):
            pos = np.vstack([pos, p])
            links += [(len(pos) - 1, int(q)) for q in ring.tolist()]
    uv, sites = uv[keep], sites[keep]
    exposure, length = exposure[keep], length[keep]
    if links:
        luv = np.unique(np.sort(np.array(links, dtype=np.int64), axis=1), axis=0)
        luv = luv[luv[:, 0] != luv[:, 1]]
        la, lb = pos[luv[:, 0]], pos[luv[:, 1]]
        uv = np.vstack([uv, luv])
        sites = np.vstack([sites, np.full((len(luv), 2), -1, dtype=np.int64)])
        exposure = np.concatenate([exposure, new.field.segment_exposure(la, lb)])
        length = np.concatenate([length, np.hypot(*(lb - la).T)])
    ok = np.isfinite(exposure)
    price = new.length_price
    edges = RoadmapEdges(uv[ok], (exposure + price * length)[ok], length[ok], exposure[ok], sites[ok])
    info = dataclasses.replace(rm.info, nodes=len(pos), edges=len(edges.uv)) if rm.info is not None else None
    return Roadmap(pos, start, rm.goal, price, edges, info=info, frame=dataclasses.replace(rm.frame, edits=edits))


def _inside(p, bounds):
    xmin, ymin, xmax, ymax = bounds
    return xmin <= p[0] <= xmax and ymin <= p[1] <= ymax


def _join_start(rm, new, pos, links):
    """A node at ``new.start`` joined to the vertices of the diagram's cells about it (the
    cell that holds it, its nearest threat's) and to the goal, as the builder joins the
    start; existing nodes within the node tolerance are reused. Returns (start id, positions)."""
    fr = rm.frame
    cells = fr.cells_about(np.asarray(new.start, float) - fr.centre)
    xmin, ymin, xmax, ymax = new.bounds
    corners = np.clip(np.vstack(cells) + fr.centre, [xmin, ymin], [xmax, ymax])
    dist, near = cKDTree(pos).query(corners)
    pos = np.vstack([pos, [new.start]])
    s = len(pos) - 1
    fresh = []
    for q, d, k in zip(corners, dist.tolist(), near.tolist()):
        if d <= fr.tol:
            links.append((s, k))
        elif all(float(np.hypot(*(q - f))) > fr.tol for f in fresh):  # a vertex of both cells once
            fresh.append(q)
    if fresh:
        first = len(pos)
        pos = np.vstack([pos, fresh])
        links += [(s, first + i) for i in range(len(fresh))]
    links.append((s, rm.goal))
    return s, pos
