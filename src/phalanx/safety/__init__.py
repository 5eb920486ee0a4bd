"""Collision and obstacle avoidance: a control-barrier-function safety filter (Wang, Ames and
Egerstedt, "Safety barrier certificates for collisions-free multirobot systems", IEEE T-RO
2017), sparse and exact, run after the tracking law and the saturation (3)."""

from .barriers import Rows, barrier_rows, lookahead_points, polygon_distance
from .filter import FilterOutput, SafetyFilter, limit_rows
from .qp import redundant, solve_small, solve_sparse
from .world import MODES, Arena, Circle, Polygon, SafetyParams, World

__all__ = ["Arena", "Circle", "FilterOutput", "MODES", "Polygon", "Rows", "SafetyFilter",
           "SafetyParams", "World", "barrier_rows", "limit_rows", "lookahead_points",
           "polygon_distance", "redundant", "solve_small", "solve_sparse"]
