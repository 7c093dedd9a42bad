"""Feedback laws: formation steering of Chapter 3."""

from trajopt.control.circle import CircleFormation, all_to_all_laplacian, circle_center
from trajopt.control.folium import FoliumFormation, LobeCountingSteering, PolarRose
from trajopt.control.parallel import ParallelFormation, course_order_parameter

__all__ = [
    "CircleFormation",
    "all_to_all_laplacian",
    "circle_center",
    "FoliumFormation",
    "LobeCountingSteering",
    "PolarRose",
    "ParallelFormation",
    "course_order_parameter",
]
