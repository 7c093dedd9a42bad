"""The ``[flow]`` table a study's problem file poses its flow with, shared by the studies.

``model = "rankine"`` or ``"uniform"`` reads the spec's own fields; a library model
(``"holland"``, :data:`trajopt.flows.FLOW_MODELS`) or a user's ``"module:Class"``
(:mod:`trajopt.flows.user`) takes that class's fields as the table's other keys. From Python,
:meth:`FlowSpec.of` wraps any :class:`~trajopt.flows.Flow` object.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows import FLOW_MODELS, RankineVortex, UniformFlow
from trajopt.flows.base import Flow
from trajopt.flows.user import check_flow, flow_fields, model_name, resolve_flow_class, send_by_value
from trajopt.problems.spec import build_fields, check_field_types, coerce, type_hints, unknown_field

__all__ = ["FlowSpec"]


@dataclass(frozen=True)
class FlowSpec:
    """Flow model and its parameters.

    ``model = "rankine"`` or ``"uniform"`` reads the fields below (those the model does not use
    are ignored). Any other model, a library one (``"holland"``) or a user's own
    ``"module:Class"`` (a subclass of :class:`trajopt.flows.Flow`, :mod:`trajopt.flows.user`),
    takes that class's fields as the table's other keys; the module is imported from ``folder``
    first, which a problem file sets to its own folder.
    """

    model: str = "rankine"  # [-] flow model: "rankine" (3.34), "uniform" (3.33), "holland" (Holland 1980), "translating_rankine" / "translating_holland" (drifting centre, §8.2.1), or a user's "module:Class"
    r_max: float = 30.0  # [L] Rankine radius of maximum wind r_max
    v_max: float = 0.6  # [L/T] Rankine maximum tangential flow speed v_max, reached at r_max
    mu: float = 0.8  # [-] Rankine decay exponent μ of the flow speed outside r_max
    psi: float = 0.5  # [-] uniform flow speed ψ relative to the vehicle's flow-relative speed
    heading: float = 0.0  # [rad] direction of the uniform flow from the real axis
    folder: str = ""  # [-] folder a "module:Class" model is imported from before sys.path (a problem file: its own folder)
    options: tuple[tuple[str, Any], ...] = ()  # [-] not a file key: another model's fields as (name, value) pairs (a file writes them as keys of [flow], e.g. b = 1.5 for "holland")
    instance: Flow | None = field(default=None, repr=False, compare=False)  # [-] not a file key: a Flow object passed from Python (FlowSpec.of)

    def __post_init__(self) -> None:
        if self.instance is None:
            check_field_types(self, "flow")
            if self.model not in _NATIVE:
                check_flow(self.build(), "flow")
        else:
            check_flow(self.instance, "flow")
        if self.model in _NATIVE:
            self.build()

    @classmethod
    def of(cls, flow: Flow) -> "FlowSpec":
        """The spec of a flow object built in Python (any :class:`trajopt.flows.Flow`).

        A Rankine or uniform flow becomes the spec's own fields (so the compiled kernels score
        it, as from a file); a library model keeps its name (``"holland"``); any other flow is kept
        as the object, named ``"module:Class"``.
        """
        if type(flow) is RankineVortex:
            return cls(model="rankine", r_max=flow.r_max, v_max=flow.v_max, mu=flow.mu)
        if type(flow) is UniformFlow:
            return cls(model="uniform", psi=flow.psi, heading=flow.heading)
        name = next((k for k, c in FLOW_MODELS.items() if c is type(flow)), model_name(type(flow)))
        send_by_value(type(flow))
        return cls(model=name, instance=flow)

    @classmethod
    def from_table(cls, table: dict, prefix: str = "flow") -> "FlowSpec":
        """Build from a problem file's ``[flow]`` table: the library models' fields, or those of
        the class ``model`` names (unknown keys refused by name)."""
        inner = [k for k in ("options", "instance") if k in table]
        if inner:
            raise ProblemValueError(f"{prefix}.{inner[0]}", "is not a problem-file key: write the model's own "
                                                            "fields as keys of [flow]")
        model = table.get("model", "rankine")
        if model in _NATIVE or not isinstance(model, str):
            return build_fields(cls, table, prefix)
        folder = table.get("folder", "")
        if not isinstance(folder, str):
            raise ProblemTypeError(f"{prefix}.folder", f"expected a string, got {folder!r}")
        flow_cls = resolve_flow_class(model, folder, f"{prefix}.model")
        accepted = flow_fields(flow_cls)
        given = {k: v for k, v in table.items() if k not in ("model", "folder")}
        unknown = sorted(set(given) - set(accepted), key=str)
        if unknown:
            raise unknown_field(prefix, str(unknown[0]), sorted(accepted) + ["folder", "model"])
        hints = type_hints(flow_cls)
        given = {k: coerce(v, hints.get(k, Any), f"{prefix}.{k}") for k, v in given.items()}
        return cls(model=model, folder=folder, options=tuple(sorted(given.items())))

    def build(self) -> Flow:
        if self.instance is not None:
            return self.instance
        if self.model == "rankine":
            return RankineVortex(r_max=self.r_max, v_max=self.v_max, mu=self.mu)
        if self.model == "uniform":
            return UniformFlow(psi=self.psi, heading=self.heading)
        flow_cls = resolve_flow_class(self.model, self.folder, "flow.model")
        try:
            return flow_cls(**dict(self.options))
        except (ProblemValueError, ProblemTypeError) as exc:
            if exc.field.startswith("flow."):
                raise
            raise type(exc)(f"flow.{exc.field}", str(exc)[len(exc.field) + 2:]) from None
        except Exception as exc:
            shown = ", ".join(f"{k}={v!r}" for k, v in self.options)
            raise ProblemValueError("flow.model", f"{self.model}({shown}) failed: {type(exc).__name__}: {exc}") from None

    def to_table(self) -> dict[str, Any]:
        """The ``[flow]`` table of a problem file that builds this flow (a report's problem.toml)."""
        table = self.describe()
        if self.folder:
            table["folder"] = self.folder
        return table

    def describe(self) -> dict[str, Any]:
        """The model and the parameters it is built with, for a report."""
        if self.model in _NATIVE:
            keep = ("r_max", "v_max", "mu") if self.model == "rankine" else ("psi", "heading")
            return {"model": self.model, **{k: getattr(self, k) for k in keep}}
        flow = self.build()
        return {"model": self.model, **{f.name: getattr(flow, f.name) for f in dataclasses.fields(flow) if f.init}}


#: the models FlowSpec's own fields describe
_NATIVE = ("rankine", "uniform")
