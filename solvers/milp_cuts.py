"""Tangent-plane cuts of a concave utility for the cutting-plane MILP (Kelley's outer approximation).

A concave per-point utility ``u_k(W_k(z))`` is majorised by every tangent plane
``u_k(W_k(ẑ)) + ⟨∂u_k, W_k(z) − W_k(ẑ)⟩``; ``W`` is linear in the lifted point (7.18), so each
plane is a linear cut ``t_k ≤ a + c·x``. How the cuts are generated follows the metric's
concave form (:attr:`trajopt.observability.metrics.Metric.form`):

* ``"eigen"`` (λ_min): ``vᵀ W_k(z) v ≥ t_k`` over unit directions ``v`` — a fixed fan at every
  operating point to start with, then the bottom eigenvector of ``W_k`` at each incumbent, at
  the points whose epigraph value overestimates λ_min;
* ``"smooth"`` (log det, −tr W⁻¹, −ξ): tangent planes at the uniform fractional design, at the
  greedy design and at each incumbent;
* ``"linear"`` (trace, diagonal elements): one plane is the utility itself, so the model is exact.
"""

from __future__ import annotations

import numpy as np

from trajopt.solvers.milp_model import CutModel
from trajopt.solvers.subset import Polytope, supergradients
from trajopt.lateral_line import DesignGramians

__all__ = ["direction_fan", "CutGenerator"]


def direction_fan(g: int, n: int) -> np.ndarray:
    """Unit directions: for G = 2 a fan of n angles in [0, π); otherwise axes and ± pair sums."""
    if g == 2:
        a = np.pi * np.arange(n) / n
        return np.stack([np.cos(a), np.sin(a)], axis=-1)
    eye = np.eye(g)
    out = [eye[i] for i in range(g)]
    for i in range(g):
        for j in range(i + 1, g):
            out += [(eye[i] + eye[j]) / np.sqrt(2), (eye[i] - eye[j]) / np.sqrt(2)]
    return np.array(out)


def _bottom_eigen(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues and eigenvectors of symmetric ``w`` (..., G, G)."""
    return np.linalg.eigh(0.5 * (w + np.swapaxes(w, -1, -2)))


class CutGenerator:
    """Adds the cuts of ``design``'s utility to a :class:`~trajopt.solvers.milp_model.CutModel`.

    Parameters
    ----------
    design : DesignGramians
        The (scaled) design whose metric the cuts majorise — the relaxed metric
        (:meth:`trajopt.observability.metrics.Metric.relaxed`), e.g. λ_min for ξ in the worst case.
    poly : Polytope
    model : CutModel
    """

    def __init__(self, design: DesignGramians, poly: Polytope, model: CutModel) -> None:
        self.design = design
        self.poly = poly
        self.model = model
        self.form = design.metric.form

    @property
    def exact(self) -> bool:
        """Whether the cuts represent the utility exactly (a linear metric)."""
        return self.form == "linear"

    def utility(self, indices: list[np.ndarray]) -> float:
        """The aggregated utility the cuts model, of a configuration."""
        return float(self.design.utility(self.design.gramian_of_indices(indices)))

    def along(self, directions: np.ndarray, k: int) -> None:
        """λ_min cuts ``t_k ≤ vᵀ W_k(x) v`` for unit ``directions`` (n, G) at point ``k``."""
        for v in directions:
            self.model.add_plane(k, 0.0, np.einsum("vij,i,j->v", self.poly.coeff[:, k], v, v))

    def at(self, x: np.ndarray, points: np.ndarray | None = None) -> bool:
        """Tangent-plane cuts at the lifted point ``x`` for operating ``points`` (default all).

        Returns False when the utility has no finite tangent plane there (a singular Gramian).
        """
        w = self.poly.gramian(x)
        ks = range(self.design.n_points) if points is None else points
        if self.form == "eigen":
            _, vec = _bottom_eigen(w)
            for k in ks:
                self.along(vec[k, :, :1].T, int(k))
            return True
        u = self.design.point_utilities(w)
        gk = supergradients(self.design, w)
        if gk is None or not np.all(np.isfinite(u)):
            return False
        c = np.einsum("vkij,kij->vk", self.poly.coeff, gk)
        const = u - c.T @ x
        for k in ks:
            self.model.add_plane(int(k), const[k], c[:, k])
        return True

    def start(self, greedy: np.ndarray, n_directions: int) -> None:
        """The starting cuts: at the greedy design, plus a fan of directions (λ_min) or the
        uniform fractional design (smooth utilities)."""
        if self.form == "eigen":
            fan = direction_fan(self.design.n_params, n_directions)
            for k in range(self.design.n_points):
                self.along(fan, k)
        elif self.form == "smooth":
            self.at(self.poly.uniform)
        self.at(greedy)

    def refine(self, indices: list[np.ndarray], t: np.ndarray, best_utility: float) -> bool:
        """Cuts at the MILP's configuration ``indices`` whose epigraph values are ``t``.

        For λ_min only the points where ``t_k`` overestimates λ_min get a cut (all of them when
        none does). Returns False when no finite tangent plane exists there.
        """
        points = None
        if self.form == "eigen":
            lam = _bottom_eigen(self.design.gramian_of_indices(indices))[0][:, 0]
            over = np.flatnonzero(lam < t - 1e-12 * max(1.0, abs(best_utility)))
            points = over if over.size else None
        return self.at(self.poly.lift(indices), points)
