"""Grid-based recursive Bayesian filter (2.22)–(2.25).

The posterior over a G-dimensional parameter grid is held as log-probability masses and
renormalised after every update with a log-sum-exp, so that many sharp likelihoods (64
sensors at sigma = 0.01) fuse without underflow. A measurement update adds the
log-likelihoods of any number of sensors and modalities (7.26); a motion update shifts the
density by known motion and blurs it with process noise (2.22), and is skipped for
time-invariant parameters (Chapters 4-5).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import posterior_kernels
from trajopt.checks import choice, fraction, per_axis
from trajopt.estimation.grid import Grid
from trajopt.estimation.likelihood import MISSING, Likelihood, Observation, collect_observations
from trajopt.estimation.motion import BOUNDARIES, propagate_log_density

__all__ = ["GridFilter", "GridHistory"]


def _marginal_bounds(shape: Sequence[int]) -> list[tuple[int, int]]:
    """Where each axis's 1-D marginal lies in the row of all marginals, one axis after another."""
    ends = np.cumsum(np.asarray(shape, dtype=np.int64))
    return [(int(e - n), int(e)) for e, n in zip(ends, shape)]


class GridFilter:
    """Grid-based recursive Bayesian filter over a parameter grid.

    Parameters
    ----------
    grid : Grid
        Parameter grid.
    prior : array_like, shape ``grid.shape``, optional
        Prior probability masses (non-negative, not all zero; normalised here). Default:
        uniform density within the cells (equal masses on a uniformly spaced grid).
    log_prior : array_like, shape ``grid.shape``, optional
        The prior as log-masses instead (``-inf`` allowed); give at most one of the two.
    sparse : bool
        Normalise over the cells within ``exp(-700)`` of the mode only (the others have exactly
        zero mass; :func:`~trajopt.estimation.posterior_kernels.log_normalise_mode`), bit for bit
        what ``sparse=False``, the dense passes over every cell, gives.

    Notes
    -----
    The posterior (2.22) with the Gaussian likelihood (2.24), fused over sensors (2.25),
    (6.10), (7.26); the estimate is the mode (2.23). State is kept as log-masses ``log P``
    with ``logsumexp(log P) = 0``.

    Examples
    --------
    A Rankine vortex (3.34) with unknown ``r_max`` and ``v_max`` (``mu = 0.8``), measured at
    sensors at complex positions ``z``:

    >>> import numpy as np
    >>> from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, as_leading
    >>> from trajopt.flows.rankine import rankine_profile
    >>> def predict(params, z):                       # the flow at z on every grid node
    ...     r_max, v_max = params
    ...     zz = as_leading(z, params)
    ...     return 1j * zz * rankine_profile(np.abs(zz), r_max, v_max, 0.8)[0]
    >>> grid = Grid.from_bounds({"r_max": (10, 60), "v_max": (0.2, 1.2)}, 51)
    >>> lik = GaussianLikelihood(predict, sigma=0.05)
    >>> z, z2 = np.array([20.0, 35j, -45.0]), np.array([10j, -25.0])
    >>> beta = predict((np.array(30.0), np.array(0.6)), z)    # noise-free readings of the truth
    >>> beta2 = predict((np.array(30.0), np.array(0.6)), z2)
    >>> filt = GridFilter(grid)
    >>> filt = filt.update(lik, beta, z=z)                                # one modality
    >>> filt = filt.update([lik.observe(beta, z=z), lik.observe(beta2, z=z2)])  # fused (7.26)
    >>> {name: round(value, 6) for name, value in filt.map_estimate().items()}
    {'r_max': 30.0, 'v_max': 0.6}
    """

    def __init__(self, grid: Grid, *, prior: object | None = None, log_prior: object | None = None,
                 sparse: bool = True) -> None:
        if not isinstance(grid, Grid):
            raise ProblemTypeError("grid", f"expected a trajopt.estimation.Grid, got {type(grid).__name__}")
        if not isinstance(sparse, (bool, np.bool_)):
            raise ProblemTypeError("sparse", f"expected true or false, got {sparse!r}")
        self.grid = grid
        self.sparse = bool(sparse)
        self._active = np.empty(int(np.prod(grid.shape)), dtype=np.int64)
        self._logp = np.empty(grid.shape)
        self._scratch = np.empty(grid.shape)
        self._prob = np.empty(grid.shape)
        # found by every normalisation: the flat index of the most probable cell and the 1-D marginals
        self._mode = -1
        self._shape = np.array(grid.shape, dtype=np.int64)
        self._marg = np.empty(int(self._shape.sum()))
        self._marg_scratch = np.empty_like(self._marg)
        self._marg_bounds = _marginal_bounds(grid.shape)
        self.n_updates = 0
        self.set_prior(prior=prior, log_prior=log_prior)

    # ------------------------------------------------------------------ state
    def set_prior(self, *, prior: object | None = None, log_prior: object | None = None) -> None:
        """Reset the posterior to a prior (uniform when neither is given)."""
        if prior is not None and log_prior is not None:
            raise ProblemValueError("prior/log_prior", "give at most one of prior and log_prior")
        if prior is None and log_prior is None:
            buf = self.grid.uniform_log_prior()
        elif prior is not None:
            p = np.asarray(prior, dtype=np.float64)
            if p.shape != self.grid.shape:
                raise ProblemValueError("prior", f"expected shape {self.grid.shape}, got {p.shape}")
            if not np.all(np.isfinite(p)) or np.any(p < 0) or not np.any(p > 0):
                raise ProblemValueError("prior", "masses must be finite, non-negative and not all zero")
            with np.errstate(divide="ignore"):
                buf = np.log(p)
        else:
            buf = np.array(log_prior, dtype=np.float64)
            if buf.shape != self.grid.shape:
                raise ProblemValueError("log_prior", f"expected shape {self.grid.shape}, got {buf.shape}")
            if np.any(np.isnan(buf)) or np.any(buf == np.inf):
                raise ProblemValueError("log_prior", "log-masses must be finite or -inf")
        np.copyto(self._scratch, buf)
        self._commit(self._scratch, "prior")
        self.n_updates = 0

    def _commit(self, buf: np.ndarray, field: str) -> None:
        """Normalise ``buf`` (log-masses) into the state; leave the state untouched on error."""
        if buf is not self._scratch:
            np.copyto(self._scratch, buf)
            buf = self._scratch
        if self.sparse:
            top, nans, mode = posterior_kernels.log_normalise_mode(buf.reshape(-1), self._prob.reshape(-1),
                                                                    self._shape, self._marg_scratch, self._active)
        else:
            top, nans, mode = posterior_kernels.log_normalise_mode_dense(buf.reshape(-1), self._prob.reshape(-1),
                                                                          self._shape, self._marg_scratch)
        if nans:
            raise ProblemValueError(
                field, f"log-likelihood is NaN at {nans} grid point(s); check predict; posterior unchanged"
            )
        if top == np.inf:
            raise ProblemValueError(field, "log-likelihood is +inf somewhere; posterior unchanged")
        if top == -np.inf:
            what = {
                "measurement": "zero likelihood at every grid point (the measurement is impossible under the model)",
                "motion_update": "every bit of probability mass left the grid",
                "prior": "the prior has zero mass everywhere",
            }[field]
            raise ProblemValueError(field, f"{what}; posterior unchanged")
        self._logp, self._scratch = self._scratch, self._logp
        self._marg, self._marg_scratch = self._marg_scratch, self._marg
        self._mode = mode

    @property
    def log_posterior(self) -> np.ndarray:
        """Log-probability masses, shape ``grid.shape`` (read-only view, logsumexp = 0)."""
        v = self._logp.view()
        v.setflags(write=False)
        return v

    @property
    def posterior(self) -> np.ndarray:
        """Probability masses of the cells, shape ``grid.shape`` (read-only view, sum = 1).

        Masses below ``exp(-700)`` times the largest are exactly zero here;
        :attr:`log_posterior` keeps their logarithms.
        """
        v = self._prob.view()
        v.setflags(write=False)
        return v

    def density(self) -> np.ndarray:
        """Probability density (mass / cell volume), shape ``grid.shape``, in inverse parameter units."""
        return self._prob / self.grid.cell_volumes()

    def kernel_buffers(self) -> tuple[np.ndarray, ...]:
        """The state as flat arrays, for a compiled loop of measurement updates.

        Returns
        -------
        (log_p, scratch, prob, marg, marg_scratch, shape, active)
            The log-masses and a buffer of their size, the masses, the marginals and a buffer of
            their size, the grid shape (int64) and the sparse normalisation's index buffer. An
            update copies ``log_p`` to ``scratch``, adds the log-likelihood there, normalises it
            (:func:`~trajopt.estimation.posterior_kernels.log_normalise_mode`, or the dense
            passes when :attr:`sparse` is False, into ``prob`` and ``marg_scratch``) and then
            swaps the pairs; :meth:`kernel_committed` tells the filter what was done.
        """
        return (self._logp.reshape(-1), self._scratch.reshape(-1), self._prob.reshape(-1), self._marg,
                self._marg_scratch, self._shape, self._active)

    def kernel_committed(self, updates: int, mode: int) -> None:
        """Take the state a compiled loop left in :meth:`kernel_buffers` after ``updates`` committed updates.

        The pairs were swapped once per update, so an odd count leaves the state in the buffers.
        """
        if updates % 2:
            self._logp, self._scratch = self._scratch, self._logp
            self._marg, self._marg_scratch = self._marg_scratch, self._marg
        if updates:
            self._mode = int(mode)
        self.n_updates += int(updates)

    def copy(self) -> GridFilter:
        """An independent copy of the filter and its posterior."""
        new = GridFilter.__new__(GridFilter)
        new.grid = self.grid
        new.sparse = self.sparse
        new._active = np.empty_like(self._active)
        new._logp = self._logp.copy()
        new._scratch = np.empty_like(self._scratch)
        new._prob = self._prob.copy()
        new._mode = self._mode
        new._shape = self._shape
        new._marg = self._marg.copy()
        new._marg_scratch = np.empty_like(self._marg)
        new._marg_bounds = self._marg_bounds
        new.n_updates = self.n_updates
        return new

    # ------------------------------------------------------------------ updates
    def update(
        self,
        likelihood: Likelihood | Observation | Sequence[Observation],
        measurement: object = MISSING,
        /,
        **inputs: Any,
    ) -> GridFilter:
        """Measurement update: multiply by the likelihood(s) and renormalise.

        Parameters
        ----------
        likelihood : Likelihood, Observation or sequence of Observation
            One likelihood (then give ``measurement`` and its ``predict`` inputs), or
            observations from :meth:`Likelihood.observe` to fuse in one update.
        measurement : array_like, shape M
            The measurement of a single likelihood.
        **inputs
            Keyword inputs of the likelihood's ``predict`` (e.g. sensor positions).

        Returns
        -------
        GridFilter
            ``self``, updated.

        Raises
        ------
        ProblemValueError
            If the log-likelihood is NaN somewhere or the measurement has zero likelihood
            everywhere; the posterior is then left unchanged.

        Notes
        -----
        (2.22) with the product of likelihoods (2.25), (7.26) computed as a sum of
        log-likelihoods, normalised by ``logsumexp``.
        """
        obs = collect_observations(likelihood, measurement, inputs)
        buf = self._scratch
        np.copyto(buf, self._logp)
        for o in obs:
            o.accumulate(buf, self.grid.mesh)
        self._commit(buf, "measurement")
        self.n_updates += 1
        return self

    def motion_update(
        self,
        shift: Mapping[str, float] | Sequence[float] | float | None = None,
        *,
        noise_std: Mapping[str, float] | Sequence[float] | float | None = None,
        boundary: str = "drop",
        compensate_interpolation: bool = True,
    ) -> GridFilter:
        """Propagate the posterior through known linear motion with Gaussian process noise.

        Parameters
        ----------
        shift : mapping of name to float, sequence of G floats, or float, optional
            Displacement of each parameter over the step, parameter units (``Psi`` applied to
            the state, e.g. ``-V_y dt``); missing names do not move.
        noise_std : mapping, sequence or float, optional
            Process-noise standard deviation per parameter over the step, parameter units
            (``sqrt`` of the diagonal of ``Sigma_p``); zero or missing means none.
        boundary : {"drop", "clamp"}
            What happens to mass pushed across the edge of the grid: ``"drop"`` discards it,
            ``"clamp"`` keeps it in the edge cells (and reflects blurred mass back). Cells
            uncovered on the inflow side get zero mass in both cases (the blur then fills
            them from their neighbours).
        compensate_interpolation : bool
            A fractional shift by linear interpolation adds the variance ``f (1 - f) h**2``
            (``f`` the fraction of a cell, ``h`` the spacing); when True this is taken off
            the process-noise variance of that axis (down to zero), so that the total added
            variance is ``Sigma_p`` whenever ``Sigma_p`` exceeds it.

        Returns
        -------
        GridFilter
            ``self``, propagated and renormalised.

        Notes
        -----
        The motion model ``N(Psi Omega(t - dt); Sigma_p)`` of (2.22), (6.13), (7.28):
        shift, then separable Gaussian blur; see
        :func:`~trajopt.estimation.motion.propagate_log_density`. Every moved or blurred
        axis must be uniformly spaced.
        """
        names = self.grid.names
        d = per_axis(shift, names, "shift")
        q = per_axis(noise_std, names, "noise_std")
        if not np.all(np.isfinite(d)):
            raise ProblemValueError("shift", "every displacement must be finite")
        if not np.all(np.isfinite(q)) or np.any(q < 0):
            raise ProblemValueError("noise_std", "every standard deviation must be finite and >= 0")
        choice(boundary, "boundary", BOUNDARIES)
        logp = propagate_log_density(
            self._logp, self.grid, d, q, boundary=boundary, compensate_interpolation=compensate_interpolation
        )
        if logp is self._logp:
            return self
        self._commit(logp, "motion_update")
        return self

    # ------------------------------------------------------------------ estimates
    def map_index(self) -> tuple[int, ...]:
        """Multi-index of the most probable cell (the first in C order where several tie).

        Found by the normalisation after every update (no extra pass over the grid).
        """
        return tuple(int(i) for i in np.unravel_index(self._mode, self.grid.shape))

    def map_estimate(self) -> dict[str, float]:
        """Mode of the posterior (2.23), as ``{name: value}`` at the most probable node."""
        return self.grid.values_at(self.map_index())

    def marginal(self, *axes: str | int, density: bool = False) -> np.ndarray:
        """Marginal over the named axes (in the order given), summing out the others.

        Parameters
        ----------
        *axes : str or int
            One or more axis names (or positions), distinct.
        density : bool
            Return a density (mass / cell area) instead of masses.

        Returns
        -------
        ndarray, shape ``(n_a, n_b, ...)``
            Masses (sum 1) or density along the requested axes.
        """
        if not axes:
            raise ProblemValueError("axes", f"name at least one axis of {', '.join(self.grid.names)}")
        idx = [self.grid.axis_index(a, "axes") for a in axes]
        if len(set(idx)) != len(idx):
            raise ProblemValueError("axes", f"axes must be distinct, got {axes}")
        others = tuple(i for i in range(self.grid.ndim) if i not in idx)
        m = self._prob.sum(axis=others) if others else self._prob.copy()
        kept = sorted(idx)
        m = np.transpose(m, [kept.index(i) for i in idx])
        if density:
            for pos, i in enumerate(idx):
                shape = [1] * len(idx)
                shape[pos] = self.grid.shape[i]
                m = m / self.grid.cell_widths(i).reshape(shape)
        return m

    def marginals(self) -> dict[str, np.ndarray]:
        """Every 1-D marginal (masses), ``{name: ndarray (n_g,)}`` — one call per time step for plots.

        Computed by the normalisation after every update (no extra pass over the grid); copies.
        """
        m = self._marg
        return {n: m[a:b].copy() for n, (a, b) in zip(self.grid.names, self._marg_bounds)}

    def mean(self) -> dict[str, float]:
        """Posterior mean ``{name: value}``."""
        return {n: float(m @ a) for n, m, a in zip(self.grid.names, self.marginals().values(), self.grid.axes)}

    def covariance(self) -> np.ndarray:
        """Posterior covariance, shape (G, G), in the order of ``grid.names``."""
        g = self.grid.ndim
        marg = list(self.marginals().values())
        mu = [float(m @ a) for m, a in zip(marg, self.grid.axes)]
        cen = [a - u for a, u in zip(self.grid.axes, mu)]
        cov = np.empty((g, g))
        for i in range(g):
            cov[i, i] = float(marg[i] @ (cen[i] * cen[i]))
            for j in range(i + 1, g):
                m2 = self.marginal(i, j)
                cov[i, j] = cov[j, i] = float(cen[i] @ m2 @ cen[j])
        return cov

    def std(self) -> dict[str, float]:
        """Posterior standard deviation per parameter ``{name: value}`` (from the 1-D marginals alone)."""
        out = {}
        for n, m, a in zip(self.grid.names, self.marginals().values(), self.grid.axes):
            mu = float(m @ a)
            out[n] = float(np.sqrt(max(float(m @ ((a - mu) * (a - mu))), 0.0)))
        return out

    def credible_interval(self, axis: str | int, level: float = 0.9) -> tuple[float, float]:
        """Equal-tailed credible interval of one parameter from its 1-D marginal.

        Parameters
        ----------
        axis : str or int
            Parameter name (or axis position).
        level : float in (0, 1)
            Probability inside the interval.

        Returns
        -------
        (float, float)
            Lower and upper end, parameter units: the ``(1 - level) / 2`` and
            ``(1 + level) / 2`` quantiles of the marginal with each cell's mass spread
            uniformly over the cell (a piecewise-linear CDF between cell edges).
        """
        i = self.grid.axis_index(axis)
        lv = fraction(level, "level", low_open=True, high_open=True)
        m = self.marginal(i)
        return _interval(m, self.grid.cell_edges(i), lv)

    def entropy(self, *, differential: bool = False) -> float:
        """Entropy of the posterior, nats.

        ``-sum P log P`` over cells; with ``differential=True`` the differential entropy of
        the piecewise-constant density, ``-sum P log(P / cell volume)``.
        """
        p = self._prob
        mask = p > 0
        h = -float(np.sum(p[mask] * self._logp[mask]))
        if differential:
            h += float(np.sum(p[mask] * np.log(self.grid.cell_volumes()[mask])))
        return h


def _interval(mass: np.ndarray, edges: np.ndarray, level: float) -> tuple[float, float]:
    cdf = np.concatenate(([0.0], np.cumsum(mass)))
    cdf /= cdf[-1]
    cdf[-1] = 1.0
    out = []
    for q in (0.5 * (1.0 - level), 0.5 * (1.0 + level)):
        k = int(np.searchsorted(cdf, q, side="left"))
        k = min(max(k, 1), cdf.size - 1)
        c0, c1 = cdf[k - 1], cdf[k]
        frac = 0.0 if c1 <= c0 else (q - c0) / (c1 - c0)
        out.append(float(edges[k - 1] + frac * (edges[k] - edges[k - 1])))
    return out[0], out[1]


class GridHistory:
    """Record a grid filter's marginals and estimates every step (for the marginal-vs-time figures).

    Parameters
    ----------
    grid : Grid
        The filter's grid.

    Notes
    -----
    A step is kept as the filter's 1-D marginals (one row, the axes one after another) and the
    flat index of its mode; the MAP and mean estimates are read off these rows when asked for, so
    steps recorded one at a time (:meth:`record`) and in blocks (:meth:`extend`) give the same
    record.

    Examples
    --------
    With the filter, likelihood and measurement of the :class:`GridFilter` example:

    >>> import numpy as np
    >>> from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, GridHistory, as_leading
    >>> from trajopt.flows.rankine import rankine_profile
    >>> def predict(params, z):
    ...     r_max, v_max = params
    ...     zz = as_leading(z, params)
    ...     return 1j * zz * rankine_profile(np.abs(zz), r_max, v_max, 0.8)[0]
    >>> grid = Grid.from_bounds({"r_max": (10, 60), "v_max": (0.2, 1.2)}, 51)
    >>> lik, z = GaussianLikelihood(predict, sigma=0.05), np.array([20.0, 35j, -45.0])
    >>> beta = predict((np.array(30.0), np.array(0.6)), z)
    >>> filt, hist = GridFilter(grid), GridHistory(grid)
    >>> for t in [0.0, 0.5, 1.0]:
    ...     filt = filt.update(lik, beta, z=z)
    ...     hist.record(filt, t)
    >>> hist.marginal("r_max").shape        # (T, n_r_max) masses, rows in time order
    (3, 51)
    >>> hist.estimates("map")["r_max"]
    array([30., 30., 30.])
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self.times: list[float] = []
        self._rows: list[np.ndarray] = []  # blocks (K, sum of axis lengths) of marginal rows
        self._modes: list[np.ndarray] = []  # blocks (K,) of flat mode indices
        self._bounds = _marginal_bounds(grid.shape)

    def record(self, filt: GridFilter, t: float | None = None) -> None:
        """Append the filter's 1-D marginals, MAP and mean (``t`` defaults to the step count)."""
        if filt.grid is not self.grid:
            raise ProblemValueError("filt", "the filter's grid is not this history's grid")
        # the marginals found by the last normalisation, one axis after another
        self._rows.append(filt._marg.copy()[None, :])
        self._modes.append(np.array([filt._mode], dtype=np.int64))
        self.times.append(float(len(self.times) if t is None else t))

    def extend(self, marginals: np.ndarray, modes: np.ndarray, times: Sequence[float]) -> None:
        """Append ``K`` steps at once: marginal rows (K, sum of axis lengths), flat mode indices (K,), times (K,).

        The rows are a filter's ``_marg`` after each of ``K`` updates (what :meth:`record` copies),
        as a compiled loop that updates the filter writes them.
        """
        marginals = np.asarray(marginals, dtype=np.float64)
        modes = np.asarray(modes, dtype=np.int64)
        width = self._bounds[-1][1]
        if marginals.ndim != 2 or marginals.shape[1] != width or modes.shape != marginals.shape[:1] \
                or len(times) != len(modes):
            raise ProblemValueError("marginals", f"expected K rows of {width} masses with K modes and K times, got "
                                                 f"{marginals.shape}, {modes.shape} and {len(times)}")
        self._rows.append(marginals.copy())
        self._modes.append(modes.copy())
        self.times.extend(float(t) for t in times)

    def __len__(self) -> int:
        return len(self.times)

    def _all_rows(self) -> np.ndarray:
        return np.concatenate(self._rows) if self._rows else np.empty((0, self._bounds[-1][1]))

    def marginal(self, name: str) -> np.ndarray:
        """Recorded 1-D marginal of ``name``, shape (T, n)."""
        i = self.grid.axis_index(name, "name")
        lo, hi = self._bounds[i]
        return self._all_rows()[:, lo:hi].copy()

    def estimates(self, kind: str = "map") -> dict[str, np.ndarray]:
        """Recorded MAP (``"map"``) or mean (``"mean"``) estimates, ``{name: (T,)}``."""
        choice(kind, "kind", ("map", "mean"))
        if kind == "mean":
            rows = self._all_rows()
            return {n: rows[:, lo:hi] @ a for n, (lo, hi), a in zip(self.grid.names, self._bounds, self.grid.axes)}
        modes = np.concatenate(self._modes) if self._modes else np.empty(0, dtype=np.int64)
        index = np.unravel_index(modes, self.grid.shape)
        return {n: a[i].astype(float) for n, a, i in zip(self.grid.names, self.grid.axes, index)}

    def to_dataset(self) -> Any:
        """The record as an ``xarray.Dataset``: ``marginal_<name>(time, <name>)``, ``map_<name>``, ``mean_<name>``."""
        import xarray as xr

        data: dict[str, Any] = {}
        coords: dict[str, Any] = {"time": np.array(self.times)}
        for n, a in zip(self.grid.names, self.grid.axes):
            coords[n] = a
            data[f"marginal_{n}"] = (("time", n), self.marginal(n))
        for kind in ("map", "mean"):
            for n, v in self.estimates(kind).items():
                data[f"{kind}_{n}"] = (("time",), v)
        return xr.Dataset(data, coords=coords)
