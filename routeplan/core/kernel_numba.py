"""The segment-exposure gradient kernel compiled with numba (extra ``[fast]``).

The same stable formulas as :mod:`routeplan.exposure` (distance-to-line form, z =
tan(θ/2) = dL/D, series for small θ), evaluated pair by pair in one compiled loop
instead of ~60 array operations. For the small calls of the refiner (tens to thousands
of segment-site pairs) the fixed cost of those operations, not the arithmetic, is what
the numpy kernel spends its time on. Results agree with the numpy kernel to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .series import C3_TERM, C5_TERM, PASSIVE, RADAR, SERIES_THETA

__all__ = ["segment_exposure_grad_compiled"]

_C3 = np.array(C3_TERM)
_C5 = np.array(C5_TERM)
_CUT = 0.5 * SERIES_THETA


@njit(cache=True, inline="always")
def _horner(c, x):
    out = x * c[-1]
    for i in range(c.shape[0] - 2, 0, -1):
        out += c[i]
        out *= x
    return out + c[0]


@njit(cache=True)
def _kernel(a, b, sites, powers, laws, c3, c5, cut, value, grad_a, grad_b):
    n_seg, n_sites = a.shape[0], sites.shape[0]
    for i in range(n_seg):
        ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        vx, vy = bx - ax, by - ay
        seg_len = math.sqrt(vx * vx + vy * vy)
        zero = seg_len == 0.0
        safe = 1.0 if zero else seg_len
        ux, uy = vx / safe, vy / safe
        val = 0.0
        s1 = s2 = sd = sr1 = sr2 = 0.0
        for j in range(n_sites):
            pw = powers[j]
            k = laws[j]
            w1x, w1y = ax - sites[j, 0], ay - sites[j, 1]
            w2x, w2y = bx - sites[j, 0], by - sites[j, 1]
            hl = w2x * w1y - w2y * w1x
            dot = w1x * w2x + w1y * w2y
            t1 = w1x * ux + w1y * uy
            rho1 = math.sqrt(w1x * w1x + w1y * w1y)
            rho2 = math.sqrt(w2x * w2x + w2y * w2y)
            r12 = rho1 * rho2
            den = abs(dot) + r12
            d_big = (hl * hl) / den if den > 0.0 else math.nan
            d_big += 2.0 * max(dot, 0.0)
            if not d_big > 0.0:  # the segment touches the site
                if pw != 0.0:
                    val = math.inf
                continue
            if zero:
                continue
            rsum = rho1 + rho2
            z = max(abs(hl) / d_big, 1e-300)
            atanz = math.atan(z)
            ld = seg_len / d_big
            inv2 = (rsum / r12) * (rsum / r12)
            # 2 I_4 = g^3 c3(theta) + ld inv^2
            if atanz >= cut:
                radar2 = (2.0 * atanz - 2.0 * z / (1.0 + z * z)) * (ld / z) ** 3 + inv2 * ld
            else:
                ul = atanz / z * ld
                radar2 = inv2 * ld + ul * ul * ul * _horner(c3, atanz * atanz)
            g = 2.0 * ld * (atanz / z)
            f1 = 1.0 / (rho1 * rho1)
            f2 = 1.0 / (rho2 * rho2)
            if k == 4:
                ik = 0.5 * radar2
                f1 *= f1
                f2 *= f2
                zz1 = z * z + 1.0
                nxt = ld * ld * ld * inv2 / zz1 + inv2 * inv2 * ld * (2.0 - zz1) * 0.125
                if atanz >= cut:
                    th = 2.0 * atanz
                    sn = 2.0 * z / zz1
                    cs = (1.0 - z * z) / zz1
                    c5v = (0.375 * th - 0.5 * sn + 0.125 * sn * cs) / th ** 5
                else:
                    c5v = _horner(c5, atanz * atanz)
                g2 = g * g
                nxt += g * g2 * g2 * c5v
            else:
                ik = g
                nxt = radar2 * 0.5
            h_over_l = hl / (seg_len * seg_len)
            val += ik * pw
            nxt *= h_over_l * k
            s1 += f1 * pw
            s2 += f2 * pw
            sd += (f1 - f2) * h_over_l * pw
            sr1 += nxt * t1 * pw
            sr2 += nxt * (t1 + seg_len) * pw
        value[i] += val
        ga_u, ga_n = -s1, sd - sr2
        gb_u, gb_n = s2, -sd + sr1
        grad_a[i, 0] += ga_u * ux - ga_n * uy
        grad_a[i, 1] += ga_u * uy + ga_n * ux
        grad_b[i, 0] += gb_u * ux - gb_n * uy
        grad_b[i, 1] += gb_u * uy + gb_n * ux


def segment_exposure_grad_compiled(a, b, sites, powers, laws):
    """Exposure and endpoint gradients of each segment (validated float arrays)."""
    n_seg = a.shape[0]
    value = np.zeros(n_seg)
    grad_a = np.zeros((n_seg, 2))
    grad_b = np.zeros((n_seg, 2))
    _kernel(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64),
            np.ascontiguousarray(sites, dtype=np.float64), np.ascontiguousarray(powers, dtype=np.float64),
            np.ascontiguousarray(laws, dtype=np.int64), _C3, _C5, _CUT, value, grad_a, grad_b)
    return value, grad_a, grad_b


assert RADAR == 4 and PASSIVE == 2  # the compiled loop spells the laws out
