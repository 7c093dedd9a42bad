"""Estimation: grid-based recursive Bayesian filter, particle filter, likelihoods, divergences.

The grid filter (2.22)–(2.25) holds log-probability masses on a named parameter grid and
fuses any number of sensors and modalities by adding log-likelihoods (7.26) (for a model linear
in one parameter, from sufficient statistics on the grid of the others); the particle
filter (2.26)–(2.27) keeps log weights and resamples when the effective sample size drops;
the KL divergence (7.23) and its symmetrised form (7.27) compare densities on a grid.
"""

from trajopt.estimation.divergence import kl_divergence, symmetric_kl
from trajopt.estimation.grid import Grid
from trajopt.estimation.grid_filter import GridFilter, GridHistory
from trajopt.estimation.likelihood import (
    CustomLikelihood,
    GaussianLikelihood,
    Likelihood,
    Observation,
    PrecomputedGaussian,
    SignLikelihood,
    as_leading,
)
from trajopt.estimation.linear_gaussian import LinearGaussianLikelihood
from trajopt.estimation.rankine_likelihood import RankineLikelihood
from trajopt.estimation.motion import blur_log_density, propagate_log_density, shift_log_density
from trajopt.estimation.particle import ParticleEstimate, ParticleFilter
from trajopt.estimation.resampling import (
    effective_sample_size,
    multinomial,
    residual,
    stratified,
    systematic,
)

__all__ = [
    "Grid",
    "GridFilter",
    "GridHistory",
    "Likelihood",
    "Observation",
    "GaussianLikelihood",
    "PrecomputedGaussian",
    "LinearGaussianLikelihood",
    "RankineLikelihood",
    "SignLikelihood",
    "CustomLikelihood",
    "as_leading",
    "shift_log_density",
    "blur_log_density",
    "propagate_log_density",
    "ParticleFilter",
    "ParticleEstimate",
    "systematic",
    "stratified",
    "multinomial",
    "residual",
    "effective_sample_size",
    "kl_divergence",
    "symmetric_kl",
]
