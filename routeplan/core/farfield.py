r"""The near/far split: exact where the threats are near, certified bounds where far.

A planar, unlimited threat field of N sites costs every segment against every site
(O(E·N)). For large N most of a segment's exposure comes from the few sites near it;
the rest is smooth. Here the sites are grouped in a pyramid of uniform grids
(:class:`SourceTree`), and each group of nearby segments meets each cell either

* **far**: through the cell's *monopole*, the exact closed-form exposure (Eqs. 3.2,
  4.2) of one pseudo-site at the cell's centre of power with the cell's total power
  (one per law), whose error is bounded by the second-order Taylor remainder
  (the first-order term vanishes at the centre of power): with
  :math:`M_2 = \sum_j p_j |s_j - c|^2` and :math:`d` the distance between the group's
  box and the cell's box,

  .. math::

     \Big|\sum_j p_j \int_{seg} \frac{dl}{|x-s_j|^k} - P \int_{seg} \frac{dl}{|x-c|^k}\Big|
     \le \tfrac12 k(k+1) \frac{M_2 L}{d^{k+2}},

  because the Hessian of :math:`r^{-k}` has norm :math:`k(k+1) r^{-k-2}`;
* or **near**: opened, down to the sites of the leaf cells, costed exactly.

A cell is taken as far when its bound is at most ``tol`` × (a lower bound of the
segment's weight, exposure + λ·length) × (its share of the field's total power). The
shares of the cells taken sum to at most 1, so the far part of every segment is off by
at most ``tol`` times its weight: the returned ``bound`` (per segment) certifies it.
The lower bound of the weight is λ·L plus the exact exposure to the segment's nearest
few sites (every term is positive).

The closed forms are the kernels of :mod:`routeplan.core.exposure` (numpy) or of
:mod:`routeplan.core.kernel_numba` (extra ``[fast]``), to rounding the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from . import exposure as _exp
from .series import PASSIVE, RADAR

__all__ = ["SourceTree", "Interactions", "NearFarField", "bounded_segment_exposure", "applies",
           "FAR_FIELD_SITES", "DEFAULT_TOLERANCE"]

FAR_FIELD_SITES = 2000
"""Fields of at least this many sites use the split (below it, exact costs are cheaper)."""
DEFAULT_TOLERANCE = 1e-6
"""Default bound on the far part's error, relative to each segment's weight."""
LEAF_SITES = 8
"""Sites per leaf cell of a uniform field."""
NEAREST = 4
"""Sites whose exact exposure makes the lower bound of a segment's weight."""
_LAWS = (RADAR, PASSIVE)
_CHUNK_PAIRS = 4_000_000  # (group, cell) pairs examined at once


def applies(field, tol):
    """Does the split pay (and apply) for ``field`` at tolerance ``tol``?"""
    return tol > 0 and field.plain and len(field) >= FAR_FIELD_SITES and field.terrain is None


@dataclass
class _Level:
    """One grid of the pyramid: its non-empty cells and their aggregates per law."""

    lo: np.ndarray  # (C, 2) box of the cell's sites
    hi: np.ndarray
    power: np.ndarray  # (C, 2): total power per law (RADAR, PASSIVE)
    centre: np.ndarray  # (C, 2, 2): centre of power per law
    coef: np.ndarray  # (C, 2): ½ k (k+1) M2 per law
    total: np.ndarray  # (C,): both laws' power
    ptr: np.ndarray  # (C + 1,): CSR of children (next finer level) or of sites (leaves)
    idx: np.ndarray


class SourceTree:
    """A pyramid of uniform grids over the sites, with monopoles and second moments.

    Parameters
    ----------
    sites : ndarray, shape (N, 2)
    powers, laws : ndarray, shape (N,)
    leaf_sites : int
        Mean sites per leaf cell of a uniform field.
    """

    def __init__(self, sites, powers, laws, leaf_sites=LEAF_SITES):
        self.sites = np.asarray(sites, float)
        self.powers = np.asarray(powers, float)
        self.laws = np.asarray(laws, int)
        n = len(self.sites)
        lo, hi = self.sites.min(axis=0), self.sites.max(axis=0)
        area = max(float(np.prod(np.maximum(hi - lo, 1e-12 * max(float(np.max(hi - lo)), 1.0)))), 1e-300)
        self.leaf = math.sqrt(area * leaf_sites / max(n, 1))
        cell = np.floor((self.sites - lo) / self.leaf).astype(np.int64)
        self.total_power = float(self.powers.sum())
        self.levels = []  # finest first
        inv_prev = None
        while True:
            key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
            uniq, inv = np.unique(key, return_inverse=True)
            self.levels.append(self._aggregate(inv, len(uniq)))
            if inv_prev is not None:  # the previous (finer) level's cells as children of these
                parent = np.zeros(self.levels[-2].total.size, np.int64)
                parent[inv_prev] = inv
                self._link(self.levels[-1], parent)
            if len(uniq) == 1:
                break
            inv_prev = inv
            cell = cell >> 1
        leaves = self.levels[0]
        order = np.argsort(self._leaf_of_sites(), kind="stable")
        leaves.ptr = np.concatenate([[0], np.cumsum(np.bincount(self._leaf_inv, minlength=leaves.total.size))])
        leaves.idx = order
        self.levels.reverse()  # coarsest first

    def _leaf_of_sites(self):
        return self._leaf_inv

    def _aggregate(self, inv, n_cells):
        if not self.levels:
            self._leaf_inv = inv
        s, p = self.sites, self.powers
        lo = np.full((n_cells, 2), np.inf)
        hi = np.full((n_cells, 2), -np.inf)
        np.minimum.at(lo, inv, s)
        np.maximum.at(hi, inv, s)
        power = np.zeros((n_cells, 2))
        centre = np.zeros((n_cells, 2, 2))
        coef = np.zeros((n_cells, 2))
        for li, k in enumerate(_LAWS):
            m = self.laws == k
            if not m.any():
                continue
            pk = np.bincount(inv[m], weights=p[m], minlength=n_cells)
            # moments about the cell box's corner: no cancellation far from the origin
            rel = s[m] - lo[inv[m]]
            safe = np.where(pk > 0, pk, 1.0)
            c = np.stack([np.bincount(inv[m], weights=p[m] * rel[:, d], minlength=n_cells) / safe for d in (0, 1)],
                         axis=1)
            dev = rel - c[inv[m]]
            m2 = np.bincount(inv[m], weights=p[m] * (dev * dev).sum(axis=1), minlength=n_cells)
            power[:, li] = pk
            centre[:, li] = c + lo
            coef[:, li] = 0.5 * k * (k + 1) * m2
        return _Level(lo, hi, power, centre, coef, power.sum(axis=1), np.zeros(1, np.int64), np.zeros(0, np.int64))

    @staticmethod
    def _link(level, parent):
        order = np.argsort(parent, kind="stable")
        level.ptr = np.concatenate([[0], np.cumsum(np.bincount(parent, minlength=level.total.size))])
        level.idx = order

    @cached_property
    def kdtree(self):
        return cKDTree(self.sites)

    def interactions(self, lo, hi, q, tol):
        """Near sites and far monopoles of groups of segments (boxes ``lo``–``hi`` (G, 2)).

        Parameters
        ----------
        lo, hi : ndarray, shape (G, 2)
            A box around every segment of each group.
        q : ndarray, shape (G,)
            A lower bound of weight / length of every segment of the group.
        tol : float
            Relative bound on the far part.

        Returns
        -------
        Interactions
        """
        groups = np.arange(len(lo))
        out = []
        budget = tol * np.asarray(q, float) / self.total_power
        step = max(1, _CHUNK_PAIRS // max(self.levels[-1].total.size // 4, 1))
        for start in range(0, len(groups), step):
            out.append(self._walk(lo, hi, budget, groups[start:start + step]))
        return Interactions.join(out, len(lo))

    def _walk(self, lo, hi, budget, groups):
        """Descend the pyramid for ``groups``: per level, cells far enough are monopoles."""
        g = groups
        c = np.arange(self.levels[0].total.size)
        g, c = np.repeat(g, c.size), np.tile(c, g.size)
        far_g, far_c, far_level, near_g, near_c = [], [], [], [], []
        coef_sum = np.zeros(len(lo))
        for li, level in enumerate(self.levels):
            gap = np.maximum(0.0, np.maximum(level.lo[c] - hi[g], lo[g] - level.hi[c]))
            d2 = (gap * gap).sum(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                err = level.coef[c, 0] / (d2 * d2 * d2) + level.coef[c, 1] / (d2 * d2)
            ok = (d2 > 0) & (err <= budget[g] * level.total[c])
            far_g.append(g[ok])
            far_c.append(c[ok])
            far_level.append(np.full(int(ok.sum()), li))
            np.add.at(coef_sum, g[ok], err[ok])
            g, c = g[~ok], c[~ok]
            if li == len(self.levels) - 1:
                near_g, near_c = g, c
                break
            counts = level.ptr[c + 1] - level.ptr[c]
            first = np.repeat(level.ptr[c], counts)
            within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
            g, c = np.repeat(g, counts), level.idx[first + within]
        return self._lists(groups, far_g, far_c, far_level, near_g, near_c, coef_sum)

    def _lists(self, groups, far_g, far_c, far_level, near_g, near_c, coef_sum):
        leaves = self.levels[-1]
        counts = leaves.ptr[near_c + 1] - leaves.ptr[near_c]
        first = np.repeat(leaves.ptr[near_c], counts)
        within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        site = leaves.idx[first + within]
        src_g = [np.repeat(near_g, counts)]
        src_xy, src_p, src_k = [self.sites[site]], [self.powers[site]], [self.laws[site]]
        for fg, fc, fl in zip(far_g, far_c, far_level):
            if fg.size == 0:
                continue
            level = self.levels[int(fl[0])]
            for li, k in enumerate(_LAWS):
                has = level.power[fc, li] > 0
                src_g.append(fg[has])
                src_xy.append(level.centre[fc[has], li])
                src_p.append(level.power[fc[has], li])
                src_k.append(np.full(int(has.sum()), k))
        gid = np.concatenate(src_g)
        order = np.argsort(gid, kind="stable")
        size = groups.max(initial=-1) + 1
        ptr = np.concatenate([[0], np.cumsum(np.bincount(gid, minlength=size))])
        near = np.bincount(src_g[0], minlength=size)
        return Interactions(ptr, np.concatenate(src_xy)[order], np.concatenate(src_p)[order],
                            np.concatenate(src_k)[order], coef_sum, near)


@dataclass
class Interactions:
    """The sources of each group of segments: near sites and far monopoles (CSR)."""

    ptr: np.ndarray  # (G + 1,)
    sources: np.ndarray  # (S, 2)
    powers: np.ndarray
    laws: np.ndarray
    coef: np.ndarray  # (G,): Σ over the group's monopoles of ½k(k+1) M2 / d^(k+2)
    near: np.ndarray  # (G,): how many of the group's sources are sites (the rest are monopoles)

    @staticmethod
    def join(parts, n_groups):
        """One table from the tables of consecutive group ranges (their sources in group order)."""
        counts = np.zeros(n_groups, np.int64)
        near = np.zeros(n_groups, np.int64)
        for p in parts:
            c = np.diff(p.ptr)
            counts[:c.size] += c
            near[:p.near.size] += p.near
        return Interactions(np.concatenate([[0], np.cumsum(counts)]), np.concatenate([p.sources for p in parts]),
                            np.concatenate([p.powers for p in parts]), np.concatenate([p.laws for p in parts]),
                            np.sum([p.coef for p in parts], axis=0), near)

    def pairs(self, group):
        """(exact, monopole) closed forms evaluated for segments of groups ``group``."""
        total = np.diff(self.ptr)[group]
        near = self.near[group]
        return int(near.sum()), int((total - near).sum())

    def evaluate(self, a, b, group, want_grad=True):
        """Exposure (and endpoint gradients) of segments ``a → b`` of groups ``group``."""
        fast = _exp._compiled_kernel()
        if fast:
            from .kernel_numba import segment_exposure_lists_compiled

            value, ga, gb = segment_exposure_lists_compiled(a, b, group, self.ptr, self.sources, self.powers,
                                                            self.laws, want_grad, threads=_exp.get_num_threads())
            return _exp._hits_have_no_gradient(value, ga, gb)
        value, ga, gb = np.zeros(len(a)), np.zeros(a.shape), np.zeros(a.shape)
        order = np.argsort(group, kind="stable")
        cuts = np.flatnonzero(np.diff(group[order])) + 1
        for rows in np.split(order, cuts):
            if rows.size == 0:
                continue
            gi = group[rows[0]]
            sl = slice(self.ptr[gi], self.ptr[gi + 1])
            v, g1, g2 = _exp.segment_exposure_grad_arrays(a[rows], b[rows], self.sources[sl], self.powers[sl],
                                                          self.laws[sl])
            value[rows], ga[rows], gb[rows] = v, g1, g2
        return value, ga, gb


def _weight_floor(tree, a, b, price):
    """A lower bound of each segment's weight per unit length: λ + exposure to its nearest sites / L."""
    length = np.hypot(*(b - a).T)
    k = min(NEAREST, len(tree.sites))
    _, near = tree.kdtree.query(0.5 * (a + b), k=k)
    near = np.asarray(near).reshape(len(a), k)
    e0 = np.zeros(len(a))
    for j in range(k):
        s = near[:, j]
        e0 += _exp.pair_exposure(a, b, tree.sites[s], tree.powers[s], tree.laws[s])
    with np.errstate(divide="ignore", invalid="ignore"):
        q = price + e0 / length
    return np.where(length > 0, q, np.inf), length, near


def _grid_groups(a, b, size):
    """Groups of segments by their midpoints' cells of side ``size``; longer segments alone."""
    mid = 0.5 * (a + b)
    length = np.hypot(*(b - a).T)
    cell = np.floor((mid - mid.min(axis=0)) / size).astype(np.int64)
    key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
    long = length > size
    key = np.where(long, -1 - np.arange(len(a)), key)
    _, group = np.unique(key, return_inverse=True)
    return group


def _group_boxes(a, b, group, n_groups, margin=0.0):
    lo = np.full((n_groups, 2), np.inf)
    hi = np.full((n_groups, 2), -np.inf)
    for p in (a, b):
        np.minimum.at(lo, group, p)
        np.maximum.at(hi, group, p)
    return lo - margin, hi + margin


def bounded_segment_exposure(a, b, tree, price, tol=DEFAULT_TOLERANCE, group_size=None):
    """Exposure of segments ``a → b`` (E, 2) with the far part bounded (module docstring).

    Parameters
    ----------
    a, b : ndarray, shape (E, 2)
    tree : SourceTree
    price : float
        λ, the length price of the segments' weights (exposure + λ·length).
    tol : float
        Bound on the far part's error, relative to each segment's weight.
    group_size : float or None
        Side of the cells that group segments (default 2 leaf cells).

    Returns
    -------
    value : ndarray, shape (E,)
    bound : ndarray, shape (E,)
        ``|value − exact| <= bound <= tol · (exact + λ·length)`` (to rounding).
    stats : dict
        ``near_pairs``, ``far_pairs``: closed forms evaluated (exact sites, monopoles).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0:
        return np.zeros(0), np.zeros(0), {"near_pairs": 0, "far_pairs": 0}
    q, length, _ = _weight_floor(tree, a, b, price)
    group = _grid_groups(a, b, group_size or 2.0 * tree.leaf)
    n_groups = int(group.max()) + 1
    lo, hi = _group_boxes(a, b, group, n_groups)
    gq = np.full(n_groups, np.inf)
    np.minimum.at(gq, group, q)
    gq = np.where(np.isfinite(gq), gq, 0.0)
    value = np.zeros(len(a))
    bound = np.zeros(len(a))
    stats = {"near_pairs": 0, "far_pairs": 0}
    # whole group ranges at a time: memory stays bounded for any E
    per = max(1, int(2e7 // max(len(tree.sites) // 4, 1)))
    order = np.argsort(group, kind="stable")
    for g0 in range(0, n_groups, per):
        g1 = min(n_groups, g0 + per)
        inter = tree.interactions(lo[g0:g1], hi[g0:g1], gq[g0:g1], tol)
        rows = order[np.searchsorted(group[order], g0):np.searchsorted(group[order], g1)]
        local = group[rows] - g0
        v, _, _ = inter.evaluate(a[rows], b[rows], local, want_grad=False)
        value[rows] = v
        bound[rows] = length[rows] * inter.coef[local]
        near, far = inter.pairs(local)
        stats["near_pairs"] += near
        stats["far_pairs"] += far
    return value, bound, stats


class NearFarField:
    """A large planar field evaluated by the near/far split, for the refiner.

    Quacks like :class:`~routeplan.core.field.ThreatField` where the refiner uses it
    (``segment_exposure_grad``, ``segment_exposure``, ``route_exposure``,
    ``route_exposure_and_grad``, ``len``). The route's segments are grouped in runs of
    :attr:`RUN` consecutive segments; each group's sources are chosen for its box grown
    by a margin, and kept while every segment stays in that box and its weight floor
    stays above the one they were chosen for: the refiner moves the route by small
    steps, so the choice is made again only a few times per stage. Every value comes
    with its certified bound (:attr:`last_bound`).
    """

    RUN = 8

    def __init__(self, field, price, tol=DEFAULT_TOLERANCE, tree=None):
        self.field = field
        self.price = float(price)
        self.tol = float(tol)
        self.tree = tree or SourceTree(*field.triple)
        self._cache = None
        self.rebuilds = 0
        self.last_bound = np.zeros(0)
        self.max_relative_bound = 0.0

    def __len__(self):
        return len(self.field)

    plain = True
    terrain = None

    def _interactions(self, a, b):
        n = len(a)
        group = np.arange(n) // self.RUN
        q, length, near = self._floor(a, b)
        c = self._cache
        if c is not None and c["n"] == n:
            inside = np.all((a >= c["lo"][group]) & (a <= c["hi"][group]) & (b >= c["lo"][group])
                            & (b <= c["hi"][group]))
            if inside and np.all(q >= c["q"][group]):
                return c["inter"], group, length
        n_groups = int(group.max()) + 1
        lo, hi = _group_boxes(a, b, group, n_groups)
        margin = 0.25 * np.maximum(hi - lo, self.tree.leaf).max(axis=1, keepdims=True)
        lo, hi = lo - margin, hi + margin
        gq = np.full(n_groups, np.inf)
        np.minimum.at(gq, group, q)
        gq = 0.5 * np.where(np.isfinite(gq), gq, 0.0)  # room for the weight to fall while the lists are kept
        inter = self.tree.interactions(lo, hi, gq, self.tol)
        self._cache = {"n": n, "lo": lo, "hi": hi, "q": gq, "inter": inter, "near": near}
        self.rebuilds += 1
        return inter, group, length

    def _floor(self, a, b):
        c = self._cache
        if c is not None and c["n"] == len(a):  # the same nearest sites: any subset gives a lower bound
            near = c["near"]
            length = np.hypot(*(b - a).T)
            e0 = np.zeros(len(a))
            t = self.tree
            for j in range(near.shape[1]):
                s = near[:, j]
                e0 += _exp.pair_exposure(a, b, t.sites[s], t.powers[s], t.laws[s])
            with np.errstate(divide="ignore", invalid="ignore"):
                q = np.where(length > 0, self.price + e0 / length, np.inf)
            return q, length, near
        return _weight_floor(self.tree, a, b, self.price)

    def segment_exposure_grad(self, a, b):
        inter, group, length = self._interactions(a, b)
        value, ga, gb = inter.evaluate(a, b, group)
        self._record(value, length * inter.coef[group], length)
        return value, ga, gb

    def segment_exposure(self, a, b, per_site=False):
        if per_site:
            return self.field.segment_exposure(a, b, per_site=True)
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        inter, group, length = self._interactions(a, b)
        value = inter.evaluate(a, b, group, want_grad=False)[0]
        self._record(value, length * inter.coef[group], length)
        return value

    def _record(self, value, bound, length):
        self.last_bound = bound
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = bound / (value + self.price * length)
        rel = rel[np.isfinite(rel)]
        if rel.size:
            self.max_relative_bound = max(self.max_relative_bound, float(rel.max()))

    def route_exposure(self, waypoints, per_threat=False):
        if per_threat:
            return self.field.route_exposure(waypoints, per_threat=True)
        w = np.asarray(waypoints, float)
        return float(self.segment_exposure(w[:-1], w[1:]).sum())

    def route_exposure_and_grad(self, waypoints):
        w = np.asarray(waypoints, float)
        val, ga, gb = self.segment_exposure_grad(w[:-1], w[1:])
        return _exp.assemble_route_grad(w, val, ga, gb)
