"""Flowfield models, vectorised over complex positions, with analytic Jacobians."""

from trajopt.flows.base import Flow, split_params
from trajopt.flows.random_field import RandomField
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.shear import LogShearFlow, log_profile
from trajopt.flows.uniform import UniformFlow

__all__ = ["Flow", "split_params", "UniformFlow", "RankineVortex", "RandomField", "LogShearFlow",
           "log_profile", "FLOW_MODELS", "make_flow"]

FLOW_MODELS: dict[str, type[Flow]] = {
    "uniform": UniformFlow,
    "rankine": RankineVortex,
    "random": RandomField,
    "log_shear": LogShearFlow,
}


def make_flow(model: str, **fields) -> Flow:
    """Build a flow by model name (``uniform``, ``rankine``, ``random``, ``log_shear``)."""
    from trajopt.errors import ProblemValueError

    try:
        cls = FLOW_MODELS[model]
    except KeyError:
        raise ProblemValueError("flow.model", f"unknown model {model!r}; accepted: {', '.join(FLOW_MODELS)}") from None
    return cls(**fields)
