"""trajopt: observability-based trajectory and sensor design.

The library half of the project: flowfield and vehicle models, feedback laws, feasibility,
batched closed-loop simulation, observability Gramians and estimators. Studies live in
``problems``; optimisation back-ends in ``solvers``.
"""

__version__ = "0.1.0"
