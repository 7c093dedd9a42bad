"""Flowfield models, vectorised over complex positions, with analytic Jacobians; the leader's wake
(two line vortices, (6.1)) and the follower's lifting-line wing with its pressure sensors (§6.1);
the Holland (1980) hurricane profile; a user's own ``Flow`` subclass resolves in :mod:`trajopt.flows.user`."""

from trajopt.flows.base import Flow, central_difference_jacobian, split_params
from trajopt.flows.gridded import GriddedFlow
from trajopt.flows.holland import HollandVortex, holland_speed
from trajopt.flows.foil import FoilObstacleFlow, FoilUniformFlow, FoilVortexFlow, JoukowskiFoil
from trajopt.flows.lifting_line import LiftingLine
from trajopt.flows.random_field import RandomField
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.translating import TranslatingHolland, TranslatingRankine
from trajopt.flows.shear import LogShearFlow, log_profile
from trajopt.flows.uniform import UniformFlow
from trajopt.flows.wake import LeaderWake

__all__ = ["Flow", "split_params", "central_difference_jacobian", "UniformFlow", "RankineVortex", "HollandVortex",
           "holland_speed", "TranslatingRankine", "TranslatingHolland", "GriddedFlow", "RandomField", "LogShearFlow",
           "log_profile", "JoukowskiFoil", "FoilUniformFlow", "FoilObstacleFlow", "FoilVortexFlow",
           "LeaderWake", "LiftingLine", "FLOW_MODELS", "make_flow"]

FLOW_MODELS: dict[str, type[Flow]] = {
    "uniform": UniformFlow,
    "rankine": RankineVortex,
    "holland": HollandVortex,
    "translating_rankine": TranslatingRankine,
    "translating_holland": TranslatingHolland,
    "gridded": GriddedFlow,
    "random": RandomField,
    "log_shear": LogShearFlow,
    "foil_uniform": FoilUniformFlow,
    "foil_obstacle": FoilObstacleFlow,
    "foil_vortex": FoilVortexFlow,
}


def make_flow(model: str, **fields) -> Flow:
    """Build a flow by model name (a key of :data:`FLOW_MODELS`)."""
    from trajopt.errors import ProblemValueError

    try:
        cls = FLOW_MODELS[model]
    except KeyError:
        raise ProblemValueError("model", f"unknown model {model!r}; accepted: {', '.join(FLOW_MODELS)}") from None
    return cls(**fields)
