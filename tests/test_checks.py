"""The one copy of each input rule (:mod:`trajopt.checks`) and the one list of parallel back-ends."""

from __future__ import annotations

import math

import joblib
import numpy as np
import pytest

import trajopt
from trajopt import checks, parallel
from trajopt.errors import ProblemTypeError, ProblemValueError


@pytest.mark.parametrize("value", [0.0, -2.5, math.nan, math.inf, -math.inf])
def test_positive_float_refuses_naming_the_field_and_unit(value):
    with pytest.raises(ProblemValueError, match=r"^flow\.r_max: must be finite and > 0 m, got"):
        checks.positive_float(value, "flow.r_max", unit="m")


@pytest.mark.parametrize("value", [True, "3", None, [1.0]])
def test_positive_float_refuses_what_is_no_number(value):
    with pytest.raises(ProblemTypeError, match="flow.r_max"):
        checks.positive_float(value, "flow.r_max")


def test_positive_float_accepts_numpy_numbers_and_zero_when_asked():
    assert checks.positive_float(np.float32(2.5), "x") == 2.5
    assert checks.positive_float(np.int64(7), "x") == 7.0
    assert checks.positive_float(0, "x", allow_zero=True) == 0.0
    with pytest.raises(ProblemValueError, match=">= 0"):
        checks.positive_float(-1e-300, "x", allow_zero=True)


def test_finite_and_count():
    assert checks.finite_float(-3.25, "foil.xi0") == -3.25
    with pytest.raises(ProblemValueError, match="foil.xi0: must be finite"):
        checks.finite_float(math.nan, "foil.xi0")
    assert checks.count(np.int32(3), "vehicles.n") == 3
    for bad in (0, -1):
        with pytest.raises(ProblemValueError, match="vehicles.n: must be an integer >= 1"):
            checks.count(bad, "vehicles.n")
    for bad in (2.0, True, "3"):
        with pytest.raises(ProblemTypeError, match="vehicles.n: expected an integer >= 1"):
            checks.count(bad, "vehicles.n")
    assert checks.count(0, "k", minimum=0) == 0


@pytest.mark.parametrize("value", [-1, 1, 2, 1000])
def test_n_jobs_accepts_every_core_or_any_positive_count(value):
    assert checks.n_jobs(value, "solver.n_jobs") == value


@pytest.mark.parametrize("value, error", [(0, ProblemValueError), (-2, ProblemValueError),
                                          (1.5, ProblemTypeError), (True, ProblemTypeError)])
def test_n_jobs_refuses_naming_the_field(value, error):
    with pytest.raises(error, match="solver.n_jobs"):
        checks.n_jobs(value, "solver.n_jobs")


def test_one_of_tells_booleans_from_integers():
    assert checks.one_of(2, "street.vortices_per_cycle", (1, 2)) == 2
    with pytest.raises(ProblemValueError, match="must be one of 1, 2, got True"):
        checks.one_of(True, "street.vortices_per_cycle", (1, 2))
    with pytest.raises(ProblemValueError, match="backend"):
        checks.choice("ray", "backend", parallel.BACKENDS)


def test_the_study_n_jobs_fields_follow_the_one_rule():
    """The files' n_jobs fields accept a count above the cores and refuse 0 and -2."""
    for name, field in (("rankine_circle_center", "solver.n_jobs"), ("adaptive_moderate", "solver.n_jobs")):
        assert trajopt.load(name, [f"{field}=100"]) is not None
        for bad in (0, -2):
            with pytest.raises(ProblemValueError, match=field.split(".")[-1]):
                trajopt.load(name, [f"{field}={bad}"])


def test_every_backend_is_accepted_by_every_place_that_takes_one():
    from trajopt.solvers.mission import MissionOptions
    from trajopt.solvers.parallel import ParallelOptions

    for backend in parallel.BACKENDS:
        assert MissionOptions(backend=backend).backend == backend
        assert ParallelOptions(backend=backend).backend == backend
    for options in (MissionOptions, ParallelOptions):
        with pytest.raises(ProblemValueError, match="backend"):
            options(backend="ray")


def test_parallel_map_caps_workers_at_the_cores_and_keeps_the_order(monkeypatch):
    asked = []
    real = joblib.Parallel

    def recording(*args, **kwargs):
        asked.append(kwargs.get("n_jobs"))
        return real(*args, **kwargs)

    monkeypatch.setattr(joblib, "Parallel", recording)
    out = parallel.parallel_map(abs, [-3, 2, -1, 5, -8], n_jobs=1000, backend="threading")
    assert out == [3, 2, 1, 5, 8]
    assert asked == [min(parallel.available_cores(), 5)]
    with pytest.raises(ProblemValueError, match="backend"):
        parallel.parallel_map(abs, [1], n_jobs=2, backend="ray")


def test_imap_unordered_runs_on_every_local_backend():
    for backend in ("loky", "threading", "sequential"):
        got = dict(parallel.imap_unordered(abs, [-4, 3, -2], n_jobs=2, backend=backend))
        assert got == {0: 4, 1: 3, 2: 2}, backend
