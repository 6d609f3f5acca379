"""Flyable paths: poses, arcs of a turn radius, Dubins paths, the minimum-time paths of
Chapter VII, corner fillets and their exact exposure."""

from .dubins import WORDS, dubins_all, dubins_path, dubins_shortest
from .path import FlightPath, Leg, Pose

__all__ = ["Pose", "Leg", "FlightPath", "WORDS", "dubins_all", "dubins_path", "dubins_shortest"]
