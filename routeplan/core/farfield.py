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
* or **near**: opened, down to the sites of the leaf cells.

Half of the tolerance goes to the monopoles. With ``q`` a lower bound of every segment's
weight per unit length in the group (λ plus the exact exposure to the segment's
:data:`NEAREST` nearest sites over its length: every term is positive), a cell is taken
far when its bound is at most ``tol/2 · q · L`` / :data:`SHARES`; a group whose taken
bounds sum to more than ``tol/2 · q · L`` is walked again with smaller shares, and at
last with shares by power (a cell may take ``P_cell / P_total`` of the budget, which
always fits). So the monopoles of every segment are off by at most ``tol/2`` of its
weight, and the reported bound is their sum.

The other half goes to the quadrature. The sources kept (sites, and the monopoles'
pseudo-sites) are costed by Gauss-Legendre quadrature of 6, 4 or 3 nodes (:data:`TIERS`:
the fewest) where its certified relative error (:func:`quadrature_bound`, from the
integrand's Bernstein ellipse) is at most ``tol/2`` of the source's own contribution,
and in closed form otherwise (the few sites near the segment). A 6-node term costs
about two thirds of a closed form, a 3-node one half of that.

Every value comes with its certified bound (monopoles + quadrature); the planner
reports the largest, and the returned route's numbers are recomputed exactly.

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
SHARES = 300
"""A cell is taken far when its bound is at most 1/SHARES of the group's budget; a group
that takes more cells than that is walked again with 4 and 16 times smaller shares, and at
last with shares by power (module docstring), which always fit."""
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
        leaf_of_site = inv_prev = None
        while True:
            key = cell[:, 0] * (int(cell[:, 1].max()) + 1) + cell[:, 1]
            uniq, inv = np.unique(key, return_inverse=True)
            level = self._aggregate(inv, len(uniq))
            if inv_prev is None:  # the leaves: their sites in CSR
                leaf_of_site = inv
                self._link(level, leaf_of_site)
            else:  # the cells of the previous (finer) level as children of these
                parent = np.zeros(self.levels[-1].total.size, np.int64)
                parent[inv_prev] = inv
                self._link(level, parent)
            self.levels.append(level)
            if len(uniq) == 1:
                break
            inv_prev = inv
            cell = cell >> 1
        self.levels.reverse()  # coarsest first

    def _aggregate(self, inv, n_cells):
        """A level's cells (``inv``: each site's cell): boxes, powers, centres, second moments."""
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
        """``level``'s children (finer cells or sites) in CSR: ``parent`` gives each child's cell."""
        order = np.argsort(parent, kind="stable")
        level.ptr = np.concatenate([[0], np.cumsum(np.bincount(parent, minlength=level.total.size))])
        level.idx = order

    @cached_property
    def kdtree(self):
        return cKDTree(self.sites)

    def interactions(self, lo, hi, q, tol, lmax):
        """Near sites and far monopoles of groups of segments (boxes ``lo``–``hi`` (G, 2)).

        Parameters
        ----------
        lo, hi : ndarray, shape (G, 2)
            A box around every segment of each group.
        q : ndarray, shape (G,)
            A lower bound of weight / length of every segment of the group.
        tol : float
            Relative bound on the error: half for the monopoles, half for the quadrature.
        lmax : ndarray, shape (G,)
            The longest segment of each group.

        Returns
        -------
        Interactions
        """
        groups = np.arange(len(lo))
        budget = 0.5 * tol * np.asarray(q, float)
        step = max(1, _CHUNK_PAIRS // max(self.levels[-1].total.size // 4, 1))
        raw = [self._walk(lo, hi, budget / SHARES, groups[i:i + step], None) for i in range(0, len(groups), step)]
        raw = _Raw.cat(raw, len(lo))
        for shares in (4 * SHARES, 16 * SHARES, None):
            over = np.flatnonzero(raw.coef > budget)
            if over.size == 0:
                break
            # more cells taken than shares: those groups again with smaller shares, at last
            # with shares by power (always within the budget)
            redo = (self._walk(lo, hi, budget / shares, over, None) if shares else
                    self._walk(lo, hi, budget / self.total_power, over, "power"))
            raw = _Raw.cat([raw.without(over), redo], len(lo))
        return raw.assemble(lo, hi, lmax, 0.5 * tol, self.leaf)

    def _walk(self, lo, hi, budget, groups, rule):
        """Descend the pyramid for ``groups``: per level, cells far enough are monopoles."""
        g = groups
        c = np.arange(self.levels[0].total.size)
        g, c = np.repeat(g, c.size), np.tile(c, g.size)
        far_g, far_c, far_level = [], [], []
        coef_sum = np.zeros(len(lo))
        for li, level in enumerate(self.levels):
            gap = np.maximum(0.0, np.maximum(level.lo[c] - hi[g], lo[g] - level.hi[c]))
            d2 = (gap * gap).sum(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                err = level.coef[c, 0] / (d2 * d2 * d2) + level.coef[c, 1] / (d2 * d2)
            ok = (d2 > 0) & (err <= (budget[g] * level.total[c] if rule == "power" else budget[g]))
            far_g.append(g[ok])
            far_c.append(c[ok])
            far_level.append(li)
            np.add.at(coef_sum, g[ok], err[ok])
            g, c = g[~ok], c[~ok]
            if li == len(self.levels) - 1:
                break
            counts = level.ptr[c + 1] - level.ptr[c]
            first = np.repeat(level.ptr[c], counts)
            within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
            g, c = np.repeat(g, counts), level.idx[first + within]
        return self._raw(g, c, far_g, far_c, far_level, coef_sum)

    def _raw(self, near_g, near_c, far_g, far_c, far_level, coef_sum):
        """The sources found by a walk: the sites of the leaves opened, the monopoles taken."""
        leaves = self.levels[-1]
        counts = leaves.ptr[near_c + 1] - leaves.ptr[near_c]
        first = np.repeat(leaves.ptr[near_c], counts)
        within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        site = leaves.idx[first + within]
        src_g = [np.repeat(near_g, counts)]
        src_xy, src_p, src_k = [self.sites[site]], [self.powers[site]], [self.laws[site]]
        is_site = [np.ones(site.size, bool)]
        for fg, fc, li in zip(far_g, far_c, far_level):
            level = self.levels[li]
            for lj, k in enumerate(_LAWS):
                has = level.power[fc, lj] > 0
                src_g.append(fg[has])
                src_xy.append(level.centre[fc[has], lj])
                src_p.append(level.power[fc[has], lj])
                src_k.append(np.full(int(has.sum()), k))
                is_site.append(np.zeros(int(has.sum()), bool))
        return _Raw(np.concatenate(src_g), np.concatenate(src_xy), np.concatenate(src_p), np.concatenate(src_k),
                    np.concatenate(is_site), coef_sum)


N_GAUSS = 6
"""Most Gauss-Legendre nodes of the quadrature of distant sources (per piece of a segment)."""
TIERS = (6, 4, 3)
"""Node counts of the quadrature: each source takes the fewest whose certified error is
within the tolerance (the farther the source, the fewer). Measured on the roadmap of a
10⁴-threat field (``benchmarks/plan_scaling.py``'s first): 27 %, 39 % and 35 % of the
quadrature sources, 30 % fewer node evaluations than 6 nodes for all; 2 nodes would
take 74 sources of 649 132."""


def gauss_rule(n):
    """The ``n``-node Gauss-Legendre rule on [0, 1]: (nodes, weights summing to 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


RULES = {n: gauss_rule(n) for n in TIERS}
"""Each tier's rule (:func:`gauss_rule`)."""
MAX_PIECES = 1
"""Most equal pieces a segment is cut into for the quadrature (pieces of about a leaf cell):
1, because on the benchmark fields (plan_scaling.py, 10⁴ threats) more pieces cost more time
than the closed forms they replace (9.9 s against 8.8 s with 8)."""
NODES01, WEIGHTS01 = RULES[N_GAUSS]  # on [0, 1], weights summing to 1


def quadrature_bound(d, far, length, law, n=N_GAUSS):
    r"""Relative error bound of ``n``-point Gauss-Legendre quadrature of one source.

    For a source at distance ``d`` from a segment of length at most ``length``, and at
    most ``far`` from any of its points, the integrand :math:`p/|x(s)-c|^k`
    (:math:`s \in [-1, 1]`) is analytic inside the Bernstein ellipse whose semi-minor
    axis is :math:`b = d/L` (its singularities are :math:`2d/L` from [−1, 1]) and
    bounded there by :math:`p (2/d)^k` (every point of that ellipse is within ``d/L``
    of [−1, 1], the singularities at least ``2d/L``), so (Trefethen, *Approximation
    Theory and Approximation Practice*, Thm 19.3, whose :math:`I_m` is the rule of
    :math:`m + 1` nodes) the error of ``n`` nodes is at most
    :math:`\frac{L}{2}\frac{64}{15} p (2/d)^k \rho^{-2(n-1)}/(\rho^2-1)`,
    :math:`\rho = b + \sqrt{b^2+1}`; the integral is at least :math:`p L / far^k`.
    (Until this was checked against the exact integral for every node count, the
    exponent read :math:`-2n`, too small a bound by :math:`\rho^2`; docs/errata.md.)
    """
    return _bound_for(_BoundTerms.of(d, far, length, law), n)


@dataclass
class _BoundTerms:
    """The parts of :func:`quadrature_bound` that do not depend on the node count."""

    pre: np.ndarray  # (64 / 30) (2 far / d)^k
    inv: np.ndarray  # rho^-2
    den: np.ndarray  # rho^2 - 1
    length: np.ndarray
    d: np.ndarray

    @staticmethod
    def of(d, far, length, law):
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            b = d / length
            rho2 = b + np.sqrt(b * b + 1.0)
            rho2 *= rho2
            ratio = 2.0 * far / d
            ratio *= ratio  # (2 far / d)^2, squared again for a radar
            ratio = np.where(np.asarray(law) == 4, ratio * ratio, ratio)
            return _BoundTerms((0.5 * 64.0 / 15.0) * ratio, 1.0 / rho2, rho2 - 1.0, length, d)


def _bound_for(terms, n):
    """:func:`quadrature_bound` of ``n`` nodes from its node-free parts."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        decay = terms.inv ** (n - 1)  # rho^(-2(n-1)): Thm 19.3's I_(n-1) has n nodes
        rel = terms.pre * decay / terms.den
    return np.where(terms.length > 0, np.where(terms.d > 0, rel, np.inf), 0.0)


@dataclass
class _Raw:
    """Sources of groups before they are sorted (a walk's output)."""

    gid: np.ndarray
    xy: np.ndarray
    p: np.ndarray
    k: np.ndarray
    site: np.ndarray
    coef: np.ndarray

    @staticmethod
    def cat(parts, n_groups):
        coef = np.zeros(n_groups)
        for r in parts:
            coef += r.coef
        return _Raw(*(np.concatenate([getattr(r, f) for r in parts]) for f in ("gid", "xy", "p", "k", "site")), coef)

    def without(self, groups):
        keep = ~np.isin(self.gid, groups)
        coef = self.coef.copy()
        coef[groups] = 0.0
        return _Raw(self.gid[keep], self.xy[keep], self.p[keep], self.k[keep], self.site[keep], coef)

    def assemble(self, lo, hi, lmax, tol_q, piece):
        """The CSR table: per group, the sources costed in closed form, then those by
        quadrature, tier by tier (:data:`TIERS`; on pieces of the segments no longer than
        about ``piece``)."""
        n_groups = len(lo)
        splits = np.clip(np.ceil(lmax / piece), 1, MAX_PIECES).astype(np.int64)
        glo, ghi = lo[self.gid], hi[self.gid]
        gap = np.maximum(0.0, np.maximum(glo - self.xy, self.xy - ghi))
        d = np.hypot(gap[:, 0], gap[:, 1])
        reach = np.maximum(np.abs(self.xy - glo), np.abs(self.xy - ghi))
        far = np.hypot(reach[:, 0], reach[:, 1])
        length = (lmax / splits)[self.gid]
        tier = np.zeros(len(d), np.int64)  # 0: closed form; t: rule TIERS[t - 1]
        rel = np.zeros(len(d))
        terms = _BoundTerms.of(d, far, length, self.k)  # computed once for every tier
        for t, n in enumerate(TIERS, start=1):
            r = _bound_for(terms, n)
            fits = r <= tol_q
            tier[fits] = t
            rel[fits] = r[fits]
        n_kinds = len(TIERS) + 1
        key = n_kinds * self.gid + tier
        order = np.argsort(key, kind="stable")  # by group, closed forms first, then tier by tier
        counts = np.bincount(key, minlength=n_kinds * n_groups).reshape(n_groups, n_kinds)
        starts = np.concatenate([[0], np.cumsum(counts.ravel())])[:-1].reshape(n_groups, n_kinds)
        ptr = np.concatenate([starts[:, 0], [len(d)]])
        quad = tier > 0
        qrel = np.zeros(n_groups)
        if quad.any():
            np.maximum.at(qrel, self.gid[quad], rel[quad])
        return Interactions(ptr, starts[:, 1].copy(), splits, self.xy[order], self.p[order], self.k[order], self.coef,
                            np.bincount(self.gid[self.site], minlength=n_groups), qrel, starts[:, 1:].copy())


@dataclass
class Interactions:
    """The sources of each group of segments (CSR): near sites and far monopoles, the
    closed-form ones first (``ptr[g]:mid[g]``), then those taken by quadrature, by tier:
    rule ``TIERS[t]`` on ``tiers[g, t]:tiers[g, t + 1]`` (the last up to ``ptr[g + 1]``)."""

    ptr: np.ndarray  # (G + 1,)
    mid: np.ndarray  # (G,)
    splits: np.ndarray  # (G,): pieces of each segment in the quadrature
    sources: np.ndarray  # (S, 2)
    powers: np.ndarray
    laws: np.ndarray
    coef: np.ndarray  # (G,): Σ over the group's monopoles of ½k(k+1) M2 / d^(k+2)
    near: np.ndarray  # (G,): how many of the group's sources are sites (the rest are monopoles)
    qrel: np.ndarray  # (G,): the largest relative error bound of its quadrature sources
    tiers: np.ndarray  # (G, len(TIERS)): where each tier's sources start (the first is ``mid``)

    def tier_ranges(self):
        """(n, starts, ends) of each quadrature tier."""
        ends = np.column_stack([self.tiers[:, 1:], self.ptr[1:]])
        return [(n, self.tiers[:, t], ends[:, t]) for t, n in enumerate(TIERS)]

    def pairs(self, group):
        """(closed-form, quadrature) source evaluations for segments of groups ``group``."""
        total = np.diff(self.ptr)[group]
        closed = (self.mid - self.ptr[:-1])[group]
        return int(closed.sum()), int(((total - closed) * self.splits[group]).sum())

    def bound(self, length, group, quad_value):
        """Certified error bound of each segment's value: monopoles and quadrature."""
        r = self.qrel[group]
        return length * self.coef[group] + r / (1.0 - r) * quad_value

    def evaluate(self, a, b, group, want_grad=True):
        """Exposure (and endpoint gradients) of segments ``a → b`` of groups ``group``;
        also the quadrature part of each value (for :meth:`bound`)."""
        fast = _exp._compiled_kernel()
        if fast:
            from .kernel_numba import segment_exposure_lists_compiled, segment_quadrature_lists_compiled

            threads = _exp.get_num_threads()
            value, ga, gb = segment_exposure_lists_compiled(a, b, group, self.ptr[:-1], self.mid, self.sources,
                                                            self.powers, self.laws, want_grad, threads=threads)
            qv, qa, qb = np.zeros(len(a)), np.zeros(a.shape), np.zeros(a.shape)
            for n, lo, hi in self.tier_ranges():
                if not np.any(hi[group] > lo[group]):
                    continue
                tv, ta, tb = segment_quadrature_lists_compiled(a, b, group, lo, hi, self.splits, self.sources,
                                                               self.powers, self.laws, *RULES[n], want_grad,
                                                               threads=threads)
                qv += tv
                qa += ta
                qb += tb
            value, ga, gb = _exp._hits_have_no_gradient(value + qv, ga + qa, gb + qb)
            return value, ga, gb, qv
        value, ga, gb, qv = np.zeros(len(a)), np.zeros(a.shape), np.zeros(a.shape), np.zeros(len(a))
        order = np.argsort(group, kind="stable")
        cuts = np.flatnonzero(np.diff(group[order])) + 1
        for rows in np.split(order, cuts):
            if rows.size == 0:
                continue
            gi = group[rows[0]]
            sl = slice(self.ptr[gi], self.mid[gi])
            v, g1, g2 = _exp.segment_exposure_grad_arrays(a[rows], b[rows], self.sources[sl], self.powers[sl],
                                                          self.laws[sl])
            q, q1, q2 = np.zeros(len(rows)), np.zeros((len(rows), 2)), np.zeros((len(rows), 2))
            for n, lo, hi in self.tier_ranges():
                sl = slice(lo[gi], hi[gi])
                tq, t1, t2 = _quadrature_numpy(a[rows], b[rows], self.sources[sl], self.powers[sl], self.laws[sl],
                                               int(self.splits[gi]), n)
                q, q1, q2 = q + tq, q1 + t1, q2 + t2
            value[rows], ga[rows], gb[rows], qv[rows] = v + q, g1 + q1, g2 + q2, q
        return value, ga, gb, qv


def _quadrature_numpy(a, b, sources, powers, laws, pieces=1, n=N_GAUSS):
    """Composite ``n``-node Gauss-Legendre quadrature (``pieces`` equal pieces) of
    segments against sources, with endpoint gradients (numpy)."""
    v = b - a
    length = np.hypot(v[:, 0], v[:, 1])
    u = np.divide(v, length[:, None], out=np.zeros_like(v), where=length[:, None] > 0)
    value, ga, gb = np.zeros(len(a)), np.zeros(a.shape), np.zeros(a.shape)
    if len(sources) == 0:
        return value, ga, gb
    nodes01, weights01 = RULES[n] if n in RULES else gauss_rule(n)
    nodes = [((piece + t) / pieces, w0 / pieces) for piece in range(pieces) for t, w0 in zip(nodes01, weights01)]
    for tau, w in nodes:
        x = a + tau * v
        d = x[:, None, :] - sources[None, :, :]
        inv = 1.0 / (d * d).sum(axis=2)
        f = powers * np.where(laws == 4, inv * inv, inv)
        fm = f.sum(axis=1)
        grad = ((-laws * f * inv)[:, :, None] * d).sum(axis=1)
        value += w * length * fm
        ga += w * (-fm[:, None] * u + length[:, None] * (1.0 - tau) * grad)
        gb += w * (fm[:, None] * u + length[:, None] * tau * grad)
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
    return np.where(length > 0, q, np.inf), length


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


def _group_boxes(a, b, group, n_groups):
    lo = np.full((n_groups, 2), np.inf)
    hi = np.full((n_groups, 2), -np.inf)
    for p in (a, b):
        np.minimum.at(lo, group, p)
        np.maximum.at(hi, group, p)
    return lo, hi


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
        Side of the cells that group segments (default 4 leaf cells).

    Returns
    -------
    value : ndarray, shape (E,)
    bound : ndarray, shape (E,)
        ``|value − exact| <= bound <= tol · (exact + λ·length)`` (to rounding).
    stats : dict
        ``closed_pairs``, ``quadrature_pairs``: sources (sites and monopoles) costed in
        closed form and by Gauss-Legendre quadrature.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == 0:
        return np.zeros(0), np.zeros(0), {"closed_pairs": 0, "quadrature_pairs": 0}
    q, length = _weight_floor(tree, a, b, price)
    group = _grid_groups(a, b, group_size or 4.0 * tree.leaf)
    n_groups = int(group.max()) + 1
    lo, hi = _group_boxes(a, b, group, n_groups)
    gq = np.full(n_groups, np.inf)
    np.minimum.at(gq, group, q)
    gq = np.where(np.isfinite(gq), gq, 0.0)
    lmax = np.zeros(n_groups)
    np.maximum.at(lmax, group, length)
    value = np.zeros(len(a))
    bound = np.zeros(len(a))
    stats = {"closed_pairs": 0, "quadrature_pairs": 0}
    # whole group ranges at a time: memory stays bounded for any E
    per = max(1, int(2e7 // max(len(tree.sites) // 4, 1)))
    order = np.argsort(group, kind="stable")
    for g0 in range(0, n_groups, per):
        g1 = min(n_groups, g0 + per)
        inter = tree.interactions(lo[g0:g1], hi[g0:g1], gq[g0:g1], tol, lmax[g0:g1])
        rows = order[np.searchsorted(group[order], g0):np.searchsorted(group[order], g1)]
        local = group[rows] - g0
        v, _, _, qv = inter.evaluate(a[rows], b[rows], local, want_grad=False)
        value[rows] = v
        bound[rows] = inter.bound(length[rows], local, qv)
        closed, quad = inter.pairs(local)
        stats["closed_pairs"] += closed
        stats["quadrature_pairs"] += quad
    return value, bound, stats


class NearFarField:
    """A large planar field evaluated by the near/far split, for the refiner.

    Quacks like :class:`~routeplan.core.field.ThreatField` where the refiner uses it
    (``segment_exposure_grad``, ``segment_exposure``, ``route_exposure``,
    ``route_exposure_and_grad``, ``len``). The route's segments are grouped in runs of
    :attr:`RUN` consecutive segments; each group's sources are chosen for its box grown
    by a margin, and kept while every segment stays in that box, no longer than allowed,
    and its weight (its value less its bound, plus λ·length) above the floor the sources
    were chosen for: the refiner moves the route by small steps, so the choice is made
    again only a few times per stage. Every value comes with its certified bound
    (:attr:`last_bound`).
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

    def _interactions(self, a, b, fresh=False):
        """The cached source lists if ``a → b`` still fits them, else new ones."""
        n = len(a)
        length = np.hypot(*(b - a).T)
        c = self._cache
        if not fresh and c is not None and c["n"] == n:
            group = c["group"]
            inside = np.all((a >= c["lo"][group]) & (a <= c["hi"][group]) & (b >= c["lo"][group])
                            & (b <= c["hi"][group]))
            if inside and np.all(length <= c["lmax"][group]):
                return c["inter"], group, length
        q, _ = _weight_floor(self.tree, a, b, self.price)
        # runs of RUN consecutive segments (runs also cut at two leaf cells of length met 8×
        # fewer closed-form sources in the coarse stage but chose their lists twice as
        # often: no faster on the benchmark field)
        group = np.arange(n) // self.RUN
        n_groups = int(group.max()) + 1
        lo, hi = _group_boxes(a, b, group, n_groups)
        margin = 0.25 * np.maximum(hi - lo, self.tree.leaf).max(axis=1, keepdims=True)
        lo, hi = lo - margin, hi + margin
        gq = np.full(n_groups, np.inf)
        np.minimum.at(gq, group, q)
        gq = 0.5 * np.where(np.isfinite(gq), gq, 0.0)  # room for the weight to fall while the lists are kept
        lmax = np.zeros(n_groups)
        np.maximum.at(lmax, group, length)
        lmax *= 1.25  # room for the segments to stretch
        inter = self.tree.interactions(lo, hi, gq, self.tol, lmax)
        self._cache = {"n": n, "group": group, "lo": lo, "hi": hi, "q": gq, "lmax": lmax, "inter": inter}
        self.rebuilds += 1
        return inter, group, length

    def _evaluate(self, a, b, want_grad):
        """Values (and gradients) with their bounds; new lists when the weight fell below
        the floor they were chosen for (the bound is certified only above it)."""
        inter, group, length = self._interactions(a, b)
        for fresh in (False, True):
            if fresh:
                inter, group, length = self._interactions(a, b, fresh=True)
            value, ga, gb, qv = inter.evaluate(a, b, group, want_grad)
            bound = inter.bound(length, group, qv)
            with np.errstate(invalid="ignore"):
                floor = np.maximum(value - bound, 0.0) + self.price * length  # the weight is at least this
            if np.all(floor >= self._cache["q"][group] * length):
                break
        self._record(value, bound, length)
        return value, ga, gb

    def segment_exposure_grad(self, a, b):
        return self._evaluate(a, b, True)

    def segment_exposure(self, a, b, per_site=False):
        if per_site:
            return self.field.segment_exposure(a, b, per_site=True)
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        return self._evaluate(a, b, False)[0]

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
