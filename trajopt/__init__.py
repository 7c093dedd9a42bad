"""trajopt: observability-based trajectory and sensor design.

Pose a design question as an optimisation problem, solve it, and check the answer in closed
loop with an estimator in the loop.

The public API (each imported when first used, so ``import trajopt`` loads no study, no
back-end and none of numba, matplotlib, casadi, pyomo or cvxpy):

* :func:`load` — a problem file or the name of a shipped one, with overrides;
* :func:`solve` — a problem with one of its methods, to a :class:`trajopt.solvers.Result`;
* :func:`run` — solve, then validate in closed loop (what ``trajopt run`` does);
* :func:`sweep` — solve and validate over a grid of field values into an ``xarray.Dataset``;
* :func:`write_report` — a result's HTML report;
* :func:`studies` — the study registry.

Layout, floors from the ground up; each imports only floors below it:

1. ground floor: :mod:`~trajopt.errors`, :mod:`~trajopt.checks`, :mod:`~trajopt.progress`,
   :mod:`~trajopt.verdict`, :mod:`~trajopt.geometry`, :mod:`~trajopt.parallel`, :mod:`~trajopt.jit`
   (numba decorators that import numba and compile on first use);
2. models: :mod:`~trajopt.flows`, :mod:`~trajopt.vehicles`, :mod:`~trajopt.control`,
   :mod:`~trajopt.kernels`, :mod:`~trajopt.estimation`, :mod:`~trajopt.simulate`;
3. :mod:`~trajopt.observability` (Gramian, metrics, sensitivity, formation Gramians);
4. sciences: :mod:`~trajopt.adaptive`, :mod:`~trajopt.wake`, :mod:`~trajopt.shear`,
   :mod:`~trajopt.lateral_line`, :mod:`~trajopt.guidance`, :mod:`~trajopt.levelset`;
5. :mod:`~trajopt.plotting` (figure helpers the studies share);
6. :mod:`trajopt.problems` (the studies) and :mod:`trajopt.solvers` (the back-ends), which meet
   only through :mod:`trajopt.solvers.protocols` and :mod:`trajopt.solvers.result`;
7. :mod:`trajopt.app`: the command line, run, sweeps, reports, reproductions, benchmarks.

``tests/test_layering.py`` holds the code to this.

Examples
--------
>>> import trajopt
>>> result = trajopt.run(trajopt.load("rankine_circle_center"))
>>> result.x
{'center_distance': 28.0, 'radius': 10.0}
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["load", "solve", "run", "sweep", "write_report", "studies", "__version__"]

_API = frozenset(__all__) - {"__version__"}


def __getattr__(name: str):
    """The public API functions, imported from :mod:`trajopt.app.api` when first asked for."""
    if name in _API:
        from trajopt.app import api

        value = getattr(api, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'trajopt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | _API)
