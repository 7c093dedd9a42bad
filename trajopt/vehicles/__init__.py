"""Vehicle motion models."""

from trajopt.vehicles.planar import PlanarParticles, course_speed, heading_for_course, turn_rate_from_course_rate

__all__ = ["PlanarParticles", "course_speed", "heading_for_course", "turn_rate_from_course_rate"]
