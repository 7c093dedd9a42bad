"""Observability: the empirical Gramian (2.15), its metrics, the ε→0 sensitivity Gramian and
the formation Gramians of Chapters 3 and 5.

* :mod:`trajopt.observability.gramian` — the empirical observability Gramian of a batch of
  perturbed simulations, accumulated while integrating;
* :mod:`trajopt.observability.metrics` — scalar measures of a Gramian (unobservability index,
  condition number, smallest eigenvalue, trace, log-determinant);
* :mod:`trajopt.observability.sensitivity` — the sensitivity (ε→0) Gramian by CasADi;
* :mod:`trajopt.observability.formations` — Gramians of circle and other formations in a flow.
"""
