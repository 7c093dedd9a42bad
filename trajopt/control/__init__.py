"""Feedback laws: formation steering of Chapter 3."""

from trajopt.control.circle import CircleFormation, all_to_all_laplacian, circle_center

__all__ = ["CircleFormation", "all_to_all_laplacian", "circle_center"]
