"""Closed-form solutions of the seed (Hebert 2001), used as a library and as ground truth.

* :func:`single_radar` — Chapter III, Theorem 3.3.1.
* :func:`passive_sensor` — Chapter IV, Theorem 4.2.1.
* :mod:`two_radar` — Sec. 6.3: bisector / go-around costs, the decision ratio,
  Lemma 6.3.1, Apollonius circles for unequal powers.
"""

from . import two_radar
from .passive import PassiveSolution, passive_sensor
from .single_radar import (
    SingleRadarSolution,
    go_around_cost,
    single_radar,
    straight_radial_cost,
)

__all__ = [
    "single_radar",
    "SingleRadarSolution",
    "go_around_cost",
    "straight_radial_cost",
    "passive_sensor",
    "PassiveSolution",
    "two_radar",
]
