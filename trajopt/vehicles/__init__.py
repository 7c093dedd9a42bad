"""Vehicle motion models: the planar particle (inertial and rotating frame) and the leader-follower
relative kinematics of Chapter 6."""

from trajopt.vehicles.follower import filter_shift, relative_rate, relative_step, relative_trajectory
from trajopt.vehicles.planar import PlanarParticles, course_speed, heading_for_course, turn_rate_from_course_rate
from trajopt.vehicles.rotating import (
    RotatingKinematics,
    RotatingParticles,
    rotating_course_speed,
    rotating_flow,
    rotating_flow_rate,
    rotating_rates_no_flow,
    rotating_speed_no_flow,
    rotating_turn_rate,
    to_inertial,
    to_rotating,
    turn_rate_no_flow,
)

__all__ = [
    "relative_rate",
    "relative_step",
    "relative_trajectory",
    "filter_shift",
    "PlanarParticles",
    "course_speed",
    "heading_for_course",
    "turn_rate_from_course_rate",
    "RotatingParticles",
    "RotatingKinematics",
    "to_rotating",
    "to_inertial",
    "rotating_flow",
    "rotating_flow_rate",
    "rotating_course_speed",
    "rotating_turn_rate",
    "rotating_rates_no_flow",
    "turn_rate_no_flow",
    "rotating_speed_no_flow",
]
