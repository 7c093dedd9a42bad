"""A researcher's own flow: a :class:`~trajopt.flows.base.Flow` subclass named ``"module:Class"``.

The empirical Gramian (2.15) needs only the ability to simulate the system, so any flow that
evaluates ``f(z; θ)`` can be posed. A problem file names one in ``[flow]`` with
``model = "myflow:LambOseen"``; the other keys of the table are that class's fields. The module is
imported from ``folder`` (a problem file's own folder unless the table says otherwise) before
``sys.path``. :func:`check_flow` evaluates the flow once at a few positions before any work and
refuses, in one line naming the field, a flow that returns the wrong shape or a non-finite value,
or whose declared parameters are not fields of its class.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
import threading
from pathlib import Path
from types import ModuleType

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows.base import Flow, central_difference_jacobian

__all__ = ["resolve_flow_class", "flow_fields", "check_flow", "model_name", "send_by_value", "CHECK_POSITIONS"]

#: positions (complex) a flow is evaluated at by :func:`check_flow`: off-centre, on both axes, far out
CHECK_POSITIONS = np.array([3.0 + 4.0j, -12.0 + 1.0j, 0.5 - 20.0j, 40.0 + 0.0j, -7.0 - 7.0j])
#: a later time a time-varying flow is also evaluated at
CHECK_TIME = 10.0
#: largest accepted difference between a flow's own Jacobian and a central difference, relative to its size
JACOBIAN_RTOL = 1e-4
_LOCK = threading.Lock()


def model_name(cls: type) -> str:
    """The ``"module:Class"`` name a problem file uses for ``cls``."""
    return f"{cls.__module__}:{cls.__qualname__}"


def _import_from(module: str, folder: Path | None, field: str) -> ModuleType:
    """Import ``module`` from ``folder`` first (a file ``folder/a/b.py`` or package
    ``folder/a/b/``), else from ``sys.path``."""
    if folder is not None:
        base = folder.joinpath(*module.split("."))
        for path in (base.with_suffix(".py"), base / "__init__.py"):
            if path.is_file():
                with _LOCK:
                    loaded = sys.modules.get(module)
                    if loaded is not None and Path(getattr(loaded, "__file__", "") or "").resolve() == path.resolve():
                        return loaded
                    spec = importlib.util.spec_from_file_location(
                        module, path, submodule_search_locations=[str(path.parent)] if path.name == "__init__.py" else None)
                    mod = importlib.util.module_from_spec(spec)
                    sys.modules[module] = mod  # dataclasses and pickle look the module up by name
                    try:
                        spec.loader.exec_module(mod)
                    except Exception as exc:
                        sys.modules.pop(module, None)
                        raise ProblemValueError(field, f"importing {path} failed: {type(exc).__name__}: {exc}") from None
                    return mod
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        where = f" in {folder} nor" if folder is not None else ""
        raise ProblemValueError(field, f"no module {module!r}{where} on the Python path ({exc})") from None
    except Exception as exc:
        raise ProblemValueError(field, f"importing {module!r} failed: {type(exc).__name__}: {exc}") from None


def send_by_value(cls: type) -> None:
    """Let parallel workers receive a user's flow class by value.

    A class defined outside trajopt pickles by reference (its module's name), which a worker can
    import only if its ``sys.path`` holds the user's folder; a worker started before the user's
    import (a reused pool) cannot. cloudpickle (joblib's copy, and the standalone one dask uses)
    is told to send the class's module by value instead.
    """
    module = cls.__module__
    if module == "trajopt" or module.startswith("trajopt.") or module == "__main__" or module not in sys.modules:
        return  # trajopt's own classes import anywhere; __main__'s go by value already
    mod = sys.modules[module]
    for name in ("joblib.externals.cloudpickle", "cloudpickle"):
        try:
            pickler = importlib.import_module(name)
        except ImportError:
            continue
        try:
            pickler.register_pickle_by_value(mod)
        except (AttributeError, ValueError):  # an old cloudpickle, or a module it will not take
            pass


def resolve_flow_class(model: str, folder: str | Path | None = None, field: str = "flow.model") -> type[Flow]:
    """The flow class a problem file's ``model`` names.

    Parameters
    ----------
    model : str
        A library model (a key of :data:`trajopt.flows.FLOW_MODELS`, e.g. ``"holland"``) or
        ``"module:Class"`` naming a subclass of :class:`~trajopt.flows.base.Flow`.
    folder : str or Path, optional
        Folder the module is imported from before ``sys.path`` (a problem file's folder).
    field : str
        The field named in errors.

    Raises
    ------
    ProblemValueError
        An unknown library name, a module that cannot be imported, a missing class, or a class
        that is not a frozen dataclass subclassing ``Flow`` with its ``param_names`` as fields.
    """
    from trajopt.flows import FLOW_MODELS

    if not isinstance(model, str):
        raise ProblemTypeError(field, f"expected a string, got {model!r}")
    if model in FLOW_MODELS:
        return FLOW_MODELS[model]
    if ":" not in model:
        raise ProblemValueError(field, f"unknown model {model!r}; accepted: {', '.join(FLOW_MODELS)}, "
                                       "or 'module:Class' naming a subclass of trajopt.flows.Flow")
    module, _, name = model.partition(":")
    if not module or not name:
        raise ProblemValueError(field, f"expected 'module:Class', got {model!r}")
    mod = _import_from(module, None if folder in (None, "") else Path(folder), field)
    obj: object = mod
    for part in name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ProblemValueError(field, f"module {module!r} ({getattr(mod, '__file__', '?')}) has no {name!r}")
    if not (isinstance(obj, type) and issubclass(obj, Flow)):
        raise ProblemValueError(field, f"{model} is not a subclass of trajopt.flows.Flow")
    check_flow_class(obj, field)
    return obj


def check_flow_class(cls: type, field: str = "flow.model") -> None:
    """Refuse a flow class whose ``param_names`` are not all fields of the dataclass."""
    name = model_name(cls)
    if not dataclasses.is_dataclass(cls):
        raise ProblemValueError(field, f"{name} must be a dataclass (@dataclass(frozen=True))")
    params = getattr(cls, "param_names", ())
    if not params:
        raise ProblemValueError(field, f"{name} declares no param_names")
    fields = {f.name for f in dataclasses.fields(cls)}
    missing = [p for p in params if p not in fields]
    if missing:
        raise ProblemValueError(field, f"{name} declares parameter(s) {', '.join(missing)} in param_names "
                                       f"that are not fields of the class (fields: {', '.join(sorted(fields))})")
    if getattr(cls, "time_varying", False):
        if cls._velocity_t is Flow._velocity_t:
            raise ProblemValueError(field, f"{name} is time_varying but does not implement _velocity_t(z, t, *params)")
    elif cls._velocity is Flow._velocity:
        raise ProblemValueError(field, f"{name} does not implement _velocity(z, *params)")


def flow_fields(cls: type) -> dict[str, dataclasses.Field]:
    """The fields a problem file may set for ``cls`` (its ``init`` dataclass fields)."""
    return {f.name: f for f in dataclasses.fields(cls) if f.init}


def check_flow(flow: Flow, field: str = "flow") -> Flow:
    """Evaluate ``flow`` once and refuse it in one line if it cannot be posed.

    The velocity at :data:`CHECK_POSITIONS` must be finite with the positions' shape, also with
    a batch of parameter vectors (the Gramian's perturbed runs); the parameter vector must be
    finite. A user's flow with its own ``_jacobian`` must agree with a central difference of its
    velocity to :data:`JACOBIAN_RTOL`; a flow without one uses the central difference.

    Returns
    -------
    Flow
        ``flow`` itself.
    """
    name = model_name(type(flow))
    where = f"{field}.model"
    try:
        theta = flow.params
    except Exception as exc:
        raise ProblemValueError(where, f"{name}.params failed: {type(exc).__name__}: {exc}") from None
    if not np.all(np.isfinite(theta)):
        bad = [n for n, v in zip(flow.param_names, theta) if not np.isfinite(v)]
        raise ProblemValueError(f"{field}.{bad[0]}", f"must be finite, got {getattr(flow, bad[0])!r}")
    z = CHECK_POSITIONS
    batch = np.broadcast_to(theta, (2, z.size, theta.size)) * np.array([1.0, 1.1])[:, None, None]
    for zz, th, expect in ((z, None, z.shape), (np.broadcast_to(z, (2, z.size)), batch, (2, z.size))):
        try:
            f = np.asarray(flow.velocity(zz, th))
        except Exception as exc:
            raise ProblemValueError(where, f"{name}._velocity raised {type(exc).__name__}: {exc}") from None
        if f.shape != expect:
            raise ProblemValueError(where, f"{name}._velocity returned shape {f.shape} for {expect} positions"
                                           if th is None else
                                           f"{name}._velocity returned shape {f.shape} for {expect[1]} positions "
                                           f"and {expect[0]} parameter vectors (expected {expect}); it must "
                                           "broadcast its parameters against z")
        if not np.all(np.isfinite(f)):
            i = int(np.flatnonzero(~np.isfinite(f.ravel()))[0]) % z.size
            raise ProblemValueError(where, f"{name}._velocity returned a non-finite value {f.ravel()[i]} at z = {z[i]}")
    if flow.time_varying:
        try:
            later = np.asarray(flow.velocity(z, None, CHECK_TIME))
        except Exception as exc:
            raise ProblemValueError(where, f"{name}._velocity_t raised {type(exc).__name__}: {exc}") from None
        if later.shape != z.shape or not np.all(np.isfinite(later)):
            raise ProblemValueError(where, f"{name}._velocity_t must return finite values of shape {z.shape} "
                                           f"at t = {CHECK_TIME:g}")
    try:
        fx, fy = flow.jacobian(z)
    except Exception as exc:
        raise ProblemValueError(where, f"{name}._jacobian raised {type(exc).__name__}: {exc}") from None
    if np.shape(fx) != z.shape or np.shape(fy) != z.shape or not (np.all(np.isfinite(fx)) and np.all(np.isfinite(fy))):
        raise ProblemValueError(where, f"{name}._jacobian must return two finite arrays of shape {z.shape}")
    own = (type(flow)._jacobian_t is not Flow._jacobian_t if flow.time_varying
           else type(flow)._jacobian is not Flow._jacobian)
    library = type(flow).__module__.startswith("trajopt.")  # tested by trajopt's own suite (kinks included)
    if own and not library:
        at = CHECK_TIME if flow.time_varying else None
        fx, fy = flow.jacobian(z, None, at) if flow.time_varying else (fx, fy)
        velocity = (lambda zz, *q: flow._velocity_t(zz, at, *q)) if flow.time_varying else flow._velocity
        cx, cy = central_difference_jacobian(velocity, z, *flow._split(z, None))
        scale = max(float(np.max(np.abs(cx))), float(np.max(np.abs(cy))), 1e-300)
        err = max(float(np.max(np.abs(fx - cx))), float(np.max(np.abs(fy - cy))))
        if err > JACOBIAN_RTOL * scale:
            raise ProblemValueError(where, f"{name}._jacobian differs from a central difference of _velocity by "
                                           f"{err / scale:.2g} of its size (accepted: {JACOBIAN_RTOL:g}); fix it or "
                                           "leave _jacobian out to use the central difference")
    return flow
