"""trajopt: observability-based trajectory and sensor design.

The library half of the project: flowfield and vehicle models, feedback laws, feasibility,
batched closed-loop simulation, observability Gramians and estimators. Studies live in
``problems``; optimisation back-ends in ``solvers``.

``trajopt.sweep(problem_or_path, grid={...}, seeds=..., n_jobs=..., backend=..., out=...)``
solves and validates a study over a grid of field values into one ``xarray.Dataset``
(:func:`trajopt.sweep_run.sweep`). The name is the function: the parallel-map helpers of the
module of the same name are imported from it by name (``from trajopt.sweep import parallel_map``).
"""

__version__ = "0.1.0"

# the module first, so that importing it later never rebinds the package's ``sweep`` to it
import trajopt.sweep as _sweep_module  # noqa: E402,F401
from trajopt.sweep_run import sweep  # noqa: E402

__all__ = ["sweep", "__version__"]
