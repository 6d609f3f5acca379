"""Table 5.1: the direct method with 1, 3, 17 waypoints on equally spaced rays (Sec. 5.2).

Costs reproduce the seed; its lengths differ slightly from a correct evaluation of the
same polylines (docs/errata.md), so lengths are checked against our own numbers.
"""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from routeplan.core.analytic import single_radar
from routeplan.core.exposure import route_exposure, route_length

RADAR = ([[0.0, 0.0]], [1.0], [4])
A = np.array([1.0, 0.0])
B = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])


def _ray_route(radii, k):
    t = np.linspace(0, math.pi / 4, k + 2)[1:-1]
    return np.vstack([A, np.column_stack([radii * np.cos(t), radii * np.sin(t)]), B])


@pytest.mark.parametrize("k,cost,length", [(1, 0.681329, 1.212614), (3, 0.631784, 1.292649)])
def test_direct_method_waypoints(k, cost, length):
    res = minimize(lambda r: route_exposure(_ray_route(r, k), RADAR), np.full(k, 1.2), method="BFGS",
                   options={"gtol": 1e-11})
    assert res.fun == pytest.approx(cost, abs=1e-6)  # the seed's cost column
    assert route_length(_ray_route(res.x, k)) == pytest.approx(length, abs=1e-6)  # ours (seed: 1.212458, 1.292690)
    assert res.fun > single_radar(1, 1, math.pi / 4).cost  # converges from above
