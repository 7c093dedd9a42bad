"""The reduced single-vortex model (7.32)–(7.33) of a Karman street, batched over particles.

Each particle is ``(y_obs, d, x_v, Γ_v)``: the obstacle's cross-stream offset and diameter (cm),
the streamwise position of the one vortex the model keeps (cm) and its circulation ((m/s)·cm,
counter-clockwise positive). The vortex rides on its row (7.32), ``y_v = y_obs − sgn(Γ_v) d/2``
— the upper edge sheds clockwise vortices (Γ < 0; the text's ``+sgn(Γ) d/2`` is the same row in
its clockwise-positive convention) — and moves downstream by (7.33),
``ẋ_v = Re g(x_v + i y_v)``, Routh's rule (7.9) for the single vortex with its images, while
``ẏ_obs = −u_1`` (7.16) and ``d``, ``Γ_v`` are constant.

Reinitialisation as vortices pass. The model keeps the vortex nearest the array (§7.4.2: the
nearest vortex dominates the signal). Consecutive vortices leave the obstacle from alternate
edges, ``1/(n ω)`` s apart with ``ω = St U/d`` (§7.1.3) and ``n`` vortices per cycle (``n = 1``
reads "vortices are shed at a rate of 0.75 Hz" literally), so they are ``Δ = U/(n ω) = d/(n St)``
apart downstream (7.32 with ``x_vj(0) = x_obs``). When the kept vortex is more than ``Δ/2``
downstream of the array's centre, the next one (``Δ`` behind it, on the other row, circulation of
opposite sign) is the nearer: the particle hands over, ``x_v ← x_v − Δ``, ``Γ_v ← −Γ_v``. Without
the handover a particle's vortex would leave the array behind and the filter would lose the street.
The prior is drawn the same way (:meth:`SingleVortexModel.nearest`): every particle starts with the
street's vortex nearest the array, within ``Δ/2`` of it (:class:`ObstaclePrior`).

Renewal of the obstacle hypothesis (:class:`RenewingModel`). ``(y_obs, d, Γ_v)`` are constant in
(7.33), but the street is not the reduced model: its vortices bend around the foil, a row that
meets the nose is carried over one side, and a second vortex is near the array at a handover.
A particle set that has settled on a wrong ``(y_obs, d)`` while the foil moved (one row seen,
the other not) has no particle near the right one, and resampling with small jitter cannot walk
it there: the posterior stays confidently wrong. The filter's motion model therefore lets each
particle's hypothesis renew — be redrawn from the prior, vortex and all — with probability
``1 − exp(−λ dt)`` per step (a jump process on the static parameters, rate ``λ`` per second), so the
transition density is ``(1 − ε) δ + ε p_0``. The bootstrap filter samples that transition and keeps
the weights; a renewed particle survives only if the measurements favour it.

Measurements (7.12)–(7.14): the normal flow component ``⟨f, e_n⟩`` (m/s) at each flow sensor's
tip and the pressure differences ``P_i − P_j``, ``P = −ρ|f|²/2`` (kPa), of the flow (7.8) with
the one vortex; the flow is evaluated in the ξ plane (:func:`trajopt.flows.moving_street.street_dw`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import CM_PER_M, JoukowskiFoil
from trajopt.flows.moving_street import to_xi, kutta_circulation, street_dw
from trajopt.lateral_line.model import LateralLine
from trajopt.lateral_line.sensors import KPA_PER_PA, pair_indices
from trajopt.jit import njit

__all__ = ["RENEWAL_RATE", "PARTICLE_NAMES", "CLEARANCE", "MIN_SPEED_FRACTION", "LineGeometry", "SingleVortexModel", "ObstaclePrior",
           "RenewingModel"]

#: Default rate (1/s) at which :class:`RenewingModel` redraws a particle's obstacle hypothesis from
#: the prior (a jump process on the static parameters, weights kept); trajopt's choice, the text
#: gives these parameters no process noise.
RENEWAL_RATE = 0.5

#: Columns of a particle.
PARTICLE_NAMES = ("y_obs", "d", "x_v", "gamma")
#: A model vortex is kept at least this fraction of R outside the disk (ξ plane).
CLEARANCE = 0.05
#: The model's vortex moves downstream at no less than this fraction of U (see :meth:`SingleVortexModel.x_velocity`).
MIN_SPEED_FRACTION = 0.5


# ---------------------------------------------------------------------- compiled particle kernels
@njit(cache=True, nogil=True)
def _model_vortex(y, d, xv, g, R, xi0, c0):
    """``s = ξ_v − ξ0`` of one particle's vortex (7.32), moved out to ``(1 + CLEARANCE) R``
    (as :meth:`SingleVortexModel.vortex_xi`)."""
    sg = 1.0 if g > 0 else (-1.0 if g < 0 else 0.0)
    s = to_xi(complex(xv, y - sg * 0.5 * d), c0, xi0) - xi0
    r = abs(s)
    lim = R * (1.0 + CLEARANCE)
    if r < lim:
        s = s * (lim / max(r, 1e-12))
    return s


@njit(cache=True, nogil=True)
def _kutta(b, c, U, R, r2, ste):
    """The Kutta circulation of one vortex ``c = −iΓ/2π`` at ``b`` (as :func:`kutta_circulation`, α = 0)."""
    w = U - U * r2 / (ste * ste) + c * (1.0 / (ste - b) - 1.0 / (ste - r2 / np.conj(b)) + 1.0 / ste)
    return (-1j * 2.0 * np.pi * R * w).real


@njit(cache=True, nogil=True)
def _log_likelihood_kernel(x, s_pts, inv_dz, uni, normals, n_flow, pi, pj, R, xi0, c0, U, p_scale, beta, inv_sig, out):
    """``out[p] = −½ Σ_m ((β_m(particle p) − beta_m) / σ_m)²`` for the one-vortex flow (7.8), (7.14).

    ``s_pts`` are the sensor points ``ξ − ξ0``, ``inv_dz`` ``1/z'(ξ)`` there, ``uni`` the uniform
    part ``U − U R²/s²`` of ``W'``; ``p_scale`` is ``−ρ/2`` in kPa per (m/s)².
    """
    n = x.shape[0]
    S = s_pts.size
    r2 = R * R
    ste = complex(c0 - xi0, 0.0)
    f = np.empty(S, dtype=np.complex128)
    pres = np.empty(S - n_flow)
    for p in range(n):
        g = x[p, 3]
        b = _model_vortex(x[p, 0], x[p, 1], x[p, 2], g, R, xi0, c0)
        c = -1j * g / (2.0 * np.pi)
        bi = r2 / np.conj(b)
        gam_c = _kutta(b, c, U, R, r2, ste)
        for k in range(S):
            sk = s_pts[k]
            dw = uni[k] + c * (1.0 / (sk - b) - 1.0 / (sk - bi) + 1.0 / sk) - 1j * gam_c / (2.0 * np.pi * sk)
            f[k] = np.conj(dw * inv_dz[k])
        acc = 0.0
        for k in range(n_flow):
            r = ((np.conj(normals[k]) * f[k]).real - beta[k]) * inv_sig[k]
            acc += r * r
        for k in range(S - n_flow):
            v = f[n_flow + k]
            pres[k] = p_scale * (v.real * v.real + v.imag * v.imag)
        for m in range(pi.size):
            r = (pres[pi[m]] - pres[pj[m]] - beta[n_flow + m]) * inv_sig[n_flow + m]
            acc += r * r
        out[p] = -0.5 * acc


@njit(cache=True, nogil=True)
def _x_velocity_kernel(x, R, xi0, c0, U, floor, out):
    """``ẋ_v = Re g`` (7.33) in cm/s, at least ``floor`` (as :meth:`SingleVortexModel.x_velocity_reference`)."""
    r2 = R * R
    ste = complex(c0 - xi0, 0.0)
    for p in range(x.shape[0]):
        g = x[p, 3]
        s = _model_vortex(x[p, 0], x[p, 1], x[p, 2], g, R, xi0, c0)
        c = -1j * g / (2.0 * np.pi)
        gam_c = _kutta(s, c, U, R, r2, ste)
        rest = U - U * r2 / (s * s) - 1j * gam_c / (2.0 * np.pi * s) - 1j * g / (2.0 * np.pi) * (-1.0 / (s - r2 / np.conj(s)) + 1.0 / s)
        xi = s + xi0
        d1 = 1.0 - c0 * c0 / (xi * xi)
        corr = 1j * g / (4.0 * np.pi) * (2.0 * c0 * c0 / (xi * xi * xi)) / d1
        u = 100.0 * (np.conj((rest + corr) / d1)).real
        out[p] = max(u, floor)


@dataclass(frozen=True)
class LineGeometry:
    """A lateral line's sensor points in the ξ plane, fixed once.

    Parameters
    ----------
    line : LateralLine
        Flow sensors (tips ``length`` cm out along the normal) and pressure sensors.
    """

    line: LateralLine
    xi: NDArray = field(init=False, repr=False, compare=False)
    normals: NDArray = field(init=False, repr=False, compare=False)
    pairs: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        tips, nrm, _ = self.line.flow_geometry()
        z = np.concatenate([tips, self.line.pressure_positions()])
        object.__setattr__(self, "xi", np.ascontiguousarray(self.line.foil.to_xi(z)))
        object.__setattr__(self, "normals", np.ascontiguousarray(nrm))
        object.__setattr__(self, "pairs", pair_indices(self.line.n_pressure))

    @property
    def n_flow(self) -> int:
        return self.line.n_flow

    @property
    def size(self) -> int:
        """``N_f + N_m``."""
        return self.line.n_flow + self.line.n_differences

    def centre_x(self) -> float:
        """Mean streamwise position of the sensor points, cm."""
        c = self.__dict__.get("_centre")
        if c is None:
            c = float(np.mean(self.line.foil.to_z(self.xi).real))
            object.__setattr__(self, "_centre", c)
        return c

    def from_flow(self, f: NDArray) -> NDArray:
        """β (7.14) from the flow ``f`` (m/s, shape (..., S)) at the sensor points: normal components, then differences."""
        nf = self.n_flow
        fn = np.real(np.conj(self.normals) * f[..., :nf])
        p = -0.5 * self.line.rho * KPA_PER_PA * (f[..., nf:].real ** 2 + f[..., nf:].imag ** 2)
        i, j = self.pairs
        return np.concatenate([fn, p[..., i] - p[..., j]], axis=-1)

    def flow(self, U: float, alpha: float, xi_v: ArrayLike, gammas: ArrayLike) -> NDArray:
        """The flow (7.8) at the sensor points for vortices ``xi_v`` (ξ plane), shape (..., S)."""
        foil = self.line.foil
        return np.conj(street_dw(foil, U, alpha, self.xi, xi_v, gammas) / foil.dz_dxi(self.xi))


@dataclass(frozen=True)
class SingleVortexModel:
    """The reduced model (7.33) on the filter's foil and lateral line (module notes).

    Parameters
    ----------
    geometry : LineGeometry
        The filter's lateral line.
    U : float
        Free-stream speed the filter assumes, m/s.
    strouhal : float
        St of the shedding (§7.1.3).
    vortices_per_cycle : {1, 2}
        Vortices shed per cycle ``1/ω`` (as :class:`~trajopt.flows.moving_street.MovingStreet`).
    frequency : float, optional
        ω in Hz when the filter knows the shedding frequency (measurable from the period of the
        lateral line's signal); the spacing is then ``U/(n ω)`` whatever a particle's ``d``.
        Without it, ``ω = St U/d`` of each particle's own ``d``.
    """

    geometry: LineGeometry
    U: float = 0.2
    strouhal: float = 0.22
    vortices_per_cycle: int = 1
    frequency: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.U) and self.U > 0):
            raise ProblemValueError("U", f"must be > 0 m/s, got {self.U}")
        if not (np.isfinite(self.strouhal) and self.strouhal > 0):
            raise ProblemValueError("strouhal", f"must be > 0, got {self.strouhal}")
        if self.vortices_per_cycle not in (1, 2):
            raise ProblemValueError("vortices_per_cycle", f"must be 1 or 2, got {self.vortices_per_cycle!r}")
        if self.frequency is not None and not (np.isfinite(self.frequency) and self.frequency > 0):
            raise ProblemValueError("frequency", f"must be > 0 Hz, got {self.frequency}")

    @property
    def foil(self) -> JoukowskiFoil:
        return self.geometry.line.foil

    def vortex_position(self, y_obs: ArrayLike, d: ArrayLike, x_v: ArrayLike, gamma: ArrayLike) -> NDArray:
        """(7.32): ``x_v + i (y_obs − sgn(Γ_v) d/2)``, cm (clockwise vortices on the upper row)."""
        return np.asarray(x_v) + 1j * (np.asarray(y_obs) - np.sign(gamma) * 0.5 * np.asarray(d))

    def spacing(self, d: ArrayLike) -> NDArray:
        """Streamwise gap between consecutive vortices, ``U/(n ω)`` cm (``n`` per cycle): ``d/(n St)``
        with ``ω = St U/d``, or from the known ``frequency``."""
        if self.frequency is not None:
            return np.full(np.shape(d), CM_PER_M * self.U / (self.vortices_per_cycle * self.frequency))
        return np.asarray(d) / (self.vortices_per_cycle * self.strouhal)

    def vortex_xi(self, particles: ArrayLike) -> NDArray:
        """The vortex of every particle in the ξ plane, moved radially out to ``(1 + CLEARANCE) R``
        where (7.32) puts it inside the foil (the straight row would cross the body; the street's
        vortices are deflected around it instead)."""
        x = np.asarray(particles, dtype=float)
        foil = self.foil
        s = foil.to_xi(self.vortex_position(x[:, 0], x[:, 1], x[:, 2], x[:, 3])) - foil.xi0
        r = np.abs(s)
        lim = foil.R * (1.0 + CLEARANCE)
        s = np.where(r < lim, s * (lim / np.maximum(r, 1e-12)), s)
        return s + foil.xi0

    def measure(self, particles: ArrayLike) -> NDArray:
        """β (7.14) of every particle's flow, shape (P, N_f + N_m)."""
        x = np.asarray(particles, dtype=float)
        xi_v = self.vortex_xi(x)[:, None]
        return self.geometry.from_flow(self.geometry.flow(self.U, 0.0, xi_v, x[:, 3:4]))

    def x_velocity(self, particles: ArrayLike) -> NDArray:
        """``ẋ_v = Re g`` (7.33), cm/s, compiled (equal to :meth:`x_velocity_reference`)."""
        x = np.ascontiguousarray(particles, dtype=float)
        f = self.foil
        out = np.empty(x.shape[0])
        _x_velocity_kernel(x, f.R, f.xi0, f.c0, self.U, MIN_SPEED_FRACTION * CM_PER_M * self.U, out)
        return out

    def x_velocity_reference(self, particles: ArrayLike) -> NDArray:
        """``ẋ_v = Re g`` (7.33), cm/s: Routh's rule (7.9) for the single vortex at its (7.32) position."""
        x = np.asarray(particles, dtype=float)
        foil = self.foil
        xi = self.vortex_xi(x)
        s = xi - foil.xi0
        r2 = foil.R**2
        g = x[:, 3]
        gam_c = kutta_circulation(foil, self.U, 0.0, xi[:, None], g[:, None])
        rest = (self.U - self.U * r2 / (s * s) - 1j * gam_c / (2.0 * np.pi * s)
                - 1j * g / (2.0 * np.pi) * (-1.0 / (s - r2 / np.conj(s)) + 1.0 / s))
        d1 = foil.dz_dxi(xi)
        corr = 1j * g / (4.0 * np.pi) * foil.d2z_dxi2(xi) / d1
        u = CM_PER_M * np.real(np.conj((rest + corr) / d1))
        # a row that grazes or crosses the body: its image would hold the vortex against the
        # surface (the street's vortices are carried around instead); the straight-line model
        # (7.32) keeps it moving at no less than MIN_SPEED_FRACTION of the free stream
        return np.maximum(u, MIN_SPEED_FRACTION * CM_PER_M * self.U)

    def propagate(self, particles: NDArray, dt: float, rng: np.random.Generator, *, u: float = 0.0) -> NDArray:
        """One step of (7.33) with the handover of the module notes; ``u`` is ``u_1`` (cm/s).

        The process noise on ``x_v`` and the jitter are the particle filter's; this is the
        deterministic part: ``y_obs −= u dt``, ``x_v += ẋ_v dt``, then the handover.
        """
        x = particles
        x[:, 0] -= u * dt
        x[:, 2] += self.x_velocity(x) * dt
        gap = self.spacing(x[:, 1])
        passed = x[:, 2] > self.geometry.centre_x() + 0.5 * gap
        x[passed, 2] -= gap[passed]
        x[passed, 3] = -x[passed, 3]
        return x

    def nearest(self, particles: NDArray) -> NDArray:
        """Make every particle's vortex the street's nearest to the array, in place: a vortex ``k``
        spacings downstream of the array's centre (beyond half a spacing) hands over ``k`` times
        (``x_v −= k Δ``, ``Γ_v`` flipped when ``k`` is odd), one upstream likewise (``k < 0``) — the
        street has a vortex within ``Δ/2`` of any point."""
        x = particles
        gap = self.spacing(x[:, 1])
        k = np.ceil((x[:, 2] - self.geometry.centre_x()) / gap - 0.5)
        x[:, 2] -= k * gap
        x[:, 3] = np.where(np.mod(k, 2.0) == 1.0, -x[:, 3], x[:, 3])
        return x

    def log_likelihood(self, particles: NDArray, beta: ArrayLike, sigma: ArrayLike) -> NDArray:
        """Gaussian log-likelihood (7.24)–(7.26) of a measurement ``beta`` per particle, up to a constant:
        ``−½ Σ ((β(particle) − beta)/σ)²`` with β of :meth:`measure`, one compiled pass per particle."""
        x = np.ascontiguousarray(particles, dtype=float)
        g = self.geometry
        beta = np.ascontiguousarray(np.broadcast_to(np.asarray(beta, dtype=float), (g.size,)))
        inv_sig = np.ascontiguousarray(1.0 / np.broadcast_to(np.asarray(sigma, dtype=float), (g.size,)))
        s_pts, inv_dz, uni = self._points
        out = np.empty(x.shape[0])
        f = self.foil
        _log_likelihood_kernel(x, s_pts, inv_dz, uni, g.normals, g.n_flow, g.pairs[0], g.pairs[1], f.R, f.xi0, f.c0,
                               self.U, -0.5 * g.line.rho * KPA_PER_PA, beta, inv_sig, out)
        return out

    @property
    def _points(self) -> tuple[NDArray, NDArray, NDArray]:
        """Sensor points ``ξ − ξ0``, ``1/z'(ξ)`` and the uniform part ``U − U R²/s²`` of ``W'`` (α = 0)."""
        cached = self.__dict__.get("_points_cache")
        if cached is None:
            f = self.foil
            sp = np.ascontiguousarray(self.geometry.xi - f.xi0)
            cached = (sp, np.ascontiguousarray(1.0 / f.dz_dxi(self.geometry.xi)), np.ascontiguousarray(self.U - self.U * f.R**2 / sp**2))
            object.__setattr__(self, "_points_cache", cached)
        return cached


def _range(name: str, r) -> tuple[float, float]:
    lo, hi = (float(v) for v in r)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ProblemValueError(name, f"expected [low, high] with low < high, got {list(r)}")
    return lo, hi


@dataclass(frozen=True)
class ObstaclePrior:
    """The filter's prior over a particle ``(y_obs, d, x_v, Γ_v)``: uniform ranges, ``|Γ_v|`` of either
    sign with equal probability, then each vortex moved to the street's nearest to the array
    (:meth:`SingleVortexModel.nearest`).

    Parameters
    ----------
    model : SingleVortexModel
    y_obs, d, x_v : (float, float)
        Ranges, cm (``d > 0``).
    gamma : (float, float)
        Range of ``|Γ_v|``, (m/s)·cm (``> 0``).
    """

    model: SingleVortexModel
    y_obs: tuple[float, float]
    d: tuple[float, float]
    x_v: tuple[float, float]
    gamma: tuple[float, float]

    def __post_init__(self) -> None:
        for name in ("y_obs", "d", "x_v", "gamma"):
            object.__setattr__(self, name, _range(name, getattr(self, name)))
        if self.d[0] <= 0 or self.gamma[0] <= 0:
            raise ProblemValueError("d" if self.d[0] <= 0 else "gamma", "the prior range must be > 0")

    def draw(self, n: int, rng: np.random.Generator) -> NDArray:
        """``n`` particles, shape (n, 4), columns :data:`PARTICLE_NAMES`."""
        x = np.column_stack([rng.uniform(*self.y_obs, n), rng.uniform(*self.d, n), rng.uniform(*self.x_v, n),
                             rng.choice([-1.0, 1.0], n) * rng.uniform(*self.gamma, n)])
        return self.model.nearest(x)


@dataclass(frozen=True)
class RenewingModel:
    """(7.33) with the handover, and each particle's hypothesis renewed from the prior at rate
    ``rate`` (module notes).

    Parameters
    ----------
    prior : ObstaclePrior
        Its ``model`` is the motion model.
    rate : float
        ``λ >= 0``, renewals per particle per second (0: the plain model).
    """

    prior: ObstaclePrior
    rate: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate >= 0):
            raise ProblemValueError("rate", f"must be >= 0 per s, got {self.rate}")

    def probability(self, dt: float) -> float:
        """``ε = 1 − exp(−λ dt)``, the chance that a particle renews in one step of ``dt`` s."""
        return float(-np.expm1(-self.rate * dt))

    def propagate(self, particles: NDArray, dt: float, rng: np.random.Generator, *, u: float = 0.0) -> NDArray:
        """:meth:`SingleVortexModel.propagate`, then the renewal of a random ``ε`` fraction, in place."""
        x = self.prior.model.propagate(particles, dt, rng, u=u)
        if self.rate > 0:
            renew = rng.random(x.shape[0]) < self.probability(dt)
            k = int(np.count_nonzero(renew))
            if k:
                x[renew] = self.prior.draw(k, rng)
        return x
