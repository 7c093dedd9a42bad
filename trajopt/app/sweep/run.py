"""Run a study over a grid of field values (and seeds): ``trajopt.sweep`` and ``trajopt sweep``.

Every combination of the swept values is one task: the problem with those overrides, solved
by its study's default method and validated in closed loop (:mod:`trajopt.app.sweep.task`). Tasks
run on loky processes or on Dask (:func:`trajopt.parallel.imap_unordered`); each finished task is
checkpointed by this process as its result arrives (:mod:`trajopt.app.sweep.store`), so a sweep
that is killed resumes where it stopped. The rows are gathered into one ``xarray.Dataset``
(:mod:`trajopt.app.sweep.dataset`), written as NetCDF, and drawn in the sweep's report
(:mod:`trajopt.app.sweep.report`).

Like :mod:`trajopt.app.cli`, this module is part of the face: it reads the study registry and
problem files, imported when a sweep runs.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.parallel import BACKENDS, available_cores, cap_workers, imap_unordered, progress_bar
from trajopt.app.sweep.plan import Axis, SweepPlan, axis_values, choose_seed_field, make_plan, parse_grid, parse_seeds
from trajopt.app.sweep.store import CheckpointStore
from trajopt.app.sweep.task import TaskInput, apply_to_problem, run_task
from trajopt import checks

__all__ = ["sweep", "run_sweep", "SweepOutcome", "default_paths", "sweep_identity"]


@dataclass(frozen=True)
class SweepOutcome:
    """A finished sweep: its dataset and how it ran.

    Attributes
    ----------
    dataset : xarray.Dataset
        See :mod:`trajopt.app.sweep.dataset`.
    plan : SweepPlan
    rows : list of dict
        One per task, in the plan's order (with each task's ``seconds``).
    resumed : int
        Tasks taken from checkpoints instead of computed.
    workers : int
        Workers used (after capping ``n_jobs`` at the tasks and cores).
    backend : str
    seconds : float
        Wall time of the sweep (checkpoint loading, tasks, gathering).
    written : dict
        Paths written, by kind (``dataset``, ``report``, ``checkpoints``).
    """

    dataset: Any
    plan: SweepPlan
    rows: list[dict]
    resumed: int
    workers: int
    backend: str
    seconds: float
    written: dict[str, Path] = field(default_factory=dict)

    @property
    def failed(self) -> list[tuple[tuple[str, ...], str]]:
        """``(overrides, message)`` of every task that raised."""
        return [(t.overrides, r["message"]) for t, r in zip(self.plan.tasks, self.rows) if r["status"] == "error"]


@dataclass(frozen=True)
class _Source:
    """The problem a sweep varies: a file's table, or a problem built in Python."""

    name: str
    digest: str
    table: dict | None
    problem: Any

    def build(self, overrides: Sequence[str]) -> Any:
        from trajopt.problems import problem_from_table
        from trajopt.problems.spec import apply_overrides, with_file_folder

        if self.table is not None:
            return problem_from_table(with_file_folder(apply_overrides(self.table, list(overrides)), self.name))
        return apply_to_problem(self.problem, overrides)


def _source(problem_or_path: Any) -> _Source:
    from trajopt.problems import resolve_problem_file, study_of
    from trajopt.problems.spec import read_toml

    if isinstance(problem_or_path, (str, Path)):
        path = resolve_problem_file(problem_or_path)
        table = read_toml(path)  # refuses a missing, unreadable or malformed file in one line
        return _Source(str(path), hashlib.sha256(Path(path).read_bytes()).hexdigest(), table, None)
    study = study_of(problem_or_path)  # refuses what is not a study's problem
    import joblib

    return _Source(f"a {study.name} problem", "object:" + joblib.hash(problem_or_path), None, problem_or_path)


def _axes(grid: Mapping[str, Any] | Sequence[str] | None) -> list[Axis]:
    """Axes from ``{field: values}`` (values a sequence, ``{start, stop, num}`` or the command
    line's ``"start:stop:num"`` / ``"a,b,c"``), or from ``--grid`` strings."""
    if grid is None:
        return []
    if isinstance(grid, Mapping):
        axes = []
        for name, values in grid.items():
            if not isinstance(name, str):
                raise ProblemTypeError("--grid", f"fields are dotted strings, got {name!r}")
            if isinstance(values, str):
                axes.append(Axis(*parse_grid(f"{name}={values}")))
            else:
                axes.append(Axis(name, axis_values(name, values)))
        return axes
    if isinstance(grid, str):
        grid = [grid]
    return [Axis(*parse_grid(text)) for text in grid]


def _check_variants(source: _Source, axes: Sequence[Axis], seed_field: str | None, seeds: Sequence[int]) -> None:
    """Build every swept value once (the others as the file has them): a bad field or value is
    refused, naming the field, before any work is done."""
    for axis in axes:
        for v in axis.values:
            source.build([f"{axis.field}={v!r}"])
    if seed_field is not None:
        source.build([f"{seed_field}={max(seeds)!r}"])


def default_paths(out: str | Path | None) -> dict[str, Path | None]:
    """Where a sweep writes beside its NetCDF file ``out``: the report folder (``out`` without
    its suffix) and the checkpoints (``<that>.tasks/``); nothing when ``out`` is None."""
    if out is None:
        return {"dataset": None, "report": None, "checkpoints": None}
    out = Path(out)
    base = out.with_suffix("")
    return {"dataset": out, "report": base, "checkpoints": base.with_name(base.name + ".tasks")}


def _check_out(out: Path) -> None:
    import os

    if out.exists() and out.is_dir():
        raise ProblemValueError("--out", f"{out} is a directory; give the NetCDF file to write")
    parent = next((p for p in [out.parent, *out.parent.parents] if p.exists()), Path("."))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ProblemValueError("--out", f"cannot write under {parent}")


def sweep_identity(plan: SweepPlan) -> str:
    """A digest naming what a sweep computes: the problem's content, every axis with its values,
    the seed field and the seeds (not how it runs: workers, back-end, resuming)."""
    import json

    doc = {"problem": plan.problem_digest, "axes": [[a.field, [repr(v) for v in a.values]] for a in plan.axes],
           "seed_field": plan.seed_field or "", "seeds": list(plan.seeds)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _describe(plan: SweepPlan) -> str:
    """A sweep in a few words, for a refusal: its axes with their lengths, and its seeds."""
    parts = [f"{a.field} ({len(a.values)} values)" for a in plan.axes]
    if plan.seed_field:
        parts.append(f"{len(plan.seeds)} seeds of {plan.seed_field}")
    return ", ".join(parts) or "the problem as written"


def _guard_out(out: Path, plan: SweepPlan, force: bool) -> None:
    """Refuse to write over a dataset of a different sweep (another problem, grid or seeds) unless ``force``.

    Raises
    ------
    trajopt.errors.ProblemValueError
        Field ``--out``: ``out`` holds a different sweep.
    """
    if force or not out.is_file():
        return
    try:
        import xarray as xr

        with xr.open_dataset(out, engine="h5netcdf") as old:
            attrs = dict(old.attrs)
            n_old = int(np.prod([old.sizes[d] for d in old["objective"].dims])) if "objective" in old else 0
            dims_old = tuple(old["objective"].dims) if "objective" in old else ()
    except Exception:  # noqa: BLE001 - an unreadable file is not a sweep to protect, but say so
        raise ProblemValueError("--out", f"{out} exists and is not a readable sweep dataset; give another --out, "
                                "or --force to replace it") from None
    mine = sweep_identity(plan)
    theirs = attrs.get("sweep_identity")
    same = theirs == mine if theirs else (attrs.get("problem_digest") == plan.problem_digest
                                          and dims_old == plan.dims and n_old == len(plan.tasks))
    if not same:
        raise ProblemValueError("--out", f"{out} holds a different sweep ({n_old} variants over "
                                f"{attrs.get('swept') or 'no field'}; this one: {len(plan.tasks)} variants over "
                                f"{_describe(plan)}); give another --out, or --force to replace it")


def _write_netcdf(ds: Any, out: Path) -> Path:
    """Write ``ds`` to a temporary file beside ``out`` and rename it into place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    staged = out.with_name(f".{out.name}.tmp")
    try:
        ds.to_netcdf(staged, engine="h5netcdf")
        staged.replace(out)
    finally:
        staged.unlink(missing_ok=True)
    return out


def run_sweep(problem_or_path: Any, grid: Mapping[str, Any] | Sequence[str] | None = None, *,
              seeds: Any = None, n_jobs: int = 1, backend: str = "loky", scheduler: str | None = None,
              out: str | Path | None = None, cache_dir: str | Path | None = None,
              report: str | Path | bool | None = None, progress: bool = True,
              on_stage: Callable[[str], None] | None = None, threads: int | None = None,
              force: bool = False) -> SweepOutcome:
    """Run a sweep and say how it ran; :func:`sweep` is this returning the dataset only.

    Parameters are those of :func:`sweep`, plus ``on_stage``, called with one line per stage
    (the command line prints them), and ``threads``: the threads each task's compiled kernels
    may use (default: the cores shared out among the workers; with a remote scheduler, the
    workers' own setting). Returns a :class:`SweepOutcome`.
    """
    t0 = time.perf_counter()
    checks.one_of(backend, "--backend", BACKENDS)
    if scheduler is not None and backend != "dask":
        raise ProblemValueError("--scheduler", "goes with --backend dask")
    checks.n_jobs(n_jobs, "--n-jobs")
    if threads is not None:
        checks.count(threads, "threads")
    source = _source(problem_or_path)
    axes = _axes(grid)
    named_field, seed_values = parse_seeds(seeds) if seeds is not None else (None, ())
    seed_field = None
    if seeds is not None:
        base = source.build([])
        from trajopt.problems import study_of

        where = (f"{Path(source.name).name} ({study_of(base).name})" if source.table is not None
                 else f"this {study_of(base).name} problem")
        seed_field = choose_seed_field(base, named_field, where)
    plan = make_plan(source.digest, axes, seed_field, seed_values)
    _check_variants(source, axes, seed_field, seed_values)
    paths = default_paths(out)
    if paths["dataset"] is not None:
        _check_out(paths["dataset"])
        _guard_out(paths["dataset"], plan, force)
    store_dir = cache_dir if cache_dir is not None else paths["checkpoints"]
    store = CheckpointStore(store_dir) if store_dir is not None else None

    rows: list[dict | None] = [store.load(t.key) if store else None for t in plan.tasks]
    pending = [i for i, r in enumerate(rows) if r is None]
    resumed = len(plan.tasks) - len(pending)
    cores = available_cores()
    if backend == "dask" and scheduler:
        workers = max(1, len(pending)) if n_jobs == -1 else min(n_jobs, max(1, len(pending)))
    else:
        workers = cap_workers(n_jobs, len(pending), cores=cores, where="--n-jobs")
        threads = max(1, cores // workers) if threads is None else threads
    where = f"on the Dask scheduler at {scheduler}" if scheduler else (
        f"on a Dask LocalCluster of {workers} worker(s)" if backend == "dask" else f"on {workers} worker(s)")
    stage = on_stage or (lambda text: None)
    if backend == "dask" and scheduler and not pending:
        from trajopt.parallel import dask_client

        with dask_client(scheduler, 1):  # refuses an unreachable scheduler, as a run with work would
            pass
    if not pending:
        stage(f"all {len(plan.tasks)} variants of {source.name} from checkpoints in {store.folder}")
    else:
        stage(f"sweeping {len(plan.tasks)} variants of {source.name} {where}"
              + (f"; {resumed} from checkpoints in {store.folder}" if resumed else ""))

    inputs = [TaskInput(source.table, source.problem, plan.tasks[i].overrides, threads) for i in pending]
    if pending:
        with progress_bar(len(plan.tasks), "variants" if progress else None, initial=resumed) as bar:
            for j, row in imap_unordered(run_task, inputs, n_jobs=workers, backend=backend, scheduler=scheduler):
                i = pending[j]
                row = {**row, "workers": workers}  # how the run that computed it ran, kept on resume
                rows[i] = row
                if store is not None:
                    task = plan.tasks[i]
                    store.save(task.key, row, {"problem": source.name, "overrides": list(task.overrides), "seed": task.seed})
                bar.update()

    from trajopt.app.sweep.dataset import to_dataset

    done = [r for r in rows if r is not None]
    ds = to_dataset(plan, done, {"problem": source.name, "sweep_identity": sweep_identity(plan)})
    written: dict[str, Path] = {}
    if store is not None:
        written["checkpoints"] = store.folder
    if paths["dataset"] is not None:
        written["dataset"] = _write_netcdf(ds, paths["dataset"])
    outcome = SweepOutcome(ds, plan, done, resumed, workers, backend, time.perf_counter() - t0, written)
    folder = _report_folder(report, paths["report"])
    if folder is not None:
        from trajopt.app.sweep.report import write_sweep_report

        stage(f"writing the sweep's report to {folder}")
        written["report"] = write_sweep_report(outcome, folder)
    return outcome


def _report_folder(report: str | Path | bool | None, default: Path | None) -> Path | None:
    if report is False:
        return None
    if report is None or report is True:
        if report is True and default is None:
            raise ProblemValueError("report", "give a folder, or out=..., for the report to go beside")
        return default
    return Path(report)


def sweep(problem_or_path: Any, grid: Mapping[str, Any] | Sequence[str] | None = None, *, seeds: Any = None,
          n_jobs: int = 1, backend: str = "loky", scheduler: str | None = None, out: str | Path | None = None,
          cache_dir: str | Path | None = None, report: str | Path | bool | None = None, progress: bool = True,
          force: bool = False):
    """Solve and validate a problem over every combination of swept field values (and seeds).

    Parameters
    ----------
    problem_or_path : str, path or problem
        A problem file (``*.toml``), the name of a shipped one (``"rankine_circle_center"``), or a
        problem built in Python.
    grid : mapping or sequence of str, optional
        ``{field: values}``, each field a dotted path as the problem file spells it and its
        values a sequence (numbers or strings), ``{"start": a, "stop": b, "num": n}`` (evenly
        spaced, both ends included) or a string ``"a:b:n"`` / ``"a,b,c"``; or the command
        line's ``["field=a:b:n", ...]``. One dimension per field, in the order given.
    seeds : str, range or sequence of int, optional
        Seeds for the study's seed field (``"0:400"`` is ``range(0, 400)``; ``"algorithm.seed=0:400"``
        names the field when a study has several). The seed is a dimension of the dataset, and
        each task gives the study its seed coordinate as it is: ``trajopt run FILE --set
        FIELD=SEED`` reproduces one cell. A study with no seed field is refused.
    n_jobs : int
        Workers (-1: every core), capped at the tasks and the cores (for a remote scheduler, at
        the tasks only). With loky and 1 worker the tasks run in this process.
    backend : {"loky", "dask"}
        ``"dask"`` runs through joblib's dask backend on ``scheduler``, or on a
        ``distributed.LocalCluster`` of ``n_jobs`` single-threaded workers started for the sweep.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    out : path, optional
        NetCDF file to write (``trajopt sweep`` defaults to ``reports/<stem>_sweep.nc``). None
        writes nothing unless ``cache_dir`` or ``report`` asks for it.
    cache_dir : path, optional
        Checkpoint folder (default with ``out``: ``<out without suffix>.tasks`` beside it). Each
        finished task is written there as it arrives; a rerun loads them and computes only the rest.
    report : path or bool, optional
        Folder of the sweep's HTML report with figures of the swept quantities (default with
        ``out``: ``<out without suffix>/``; False: none).
    progress : bool
        A tqdm bar with ETA on stderr (drawn only when stderr is a terminal).
    force : bool
        Replace ``out`` when it holds a different sweep (another problem, grid or seeds); without
        it such an ``out`` is refused before any work. The same sweep is always resumed.

    Returns
    -------
    xarray.Dataset
        Dimensions: the swept fields in order, then ``seed``; variables ``objective``,
        ``x_<decision>``, ``status``, ``message``, ``passed`` and ``check_<name>`` (see
        :mod:`trajopt.app.sweep.dataset`). It does not depend on ``n_jobs``, the back-end, the
        order in which tasks finish, or on resuming.

    Raises
    ------
    trajopt.errors.ProblemValueError, trajopt.errors.ProblemTypeError
        Before any work, naming the option (``--grid FIELD``, ``--seeds``, ``--n-jobs``,
        ``--backend``, ``--scheduler``, ``--out``, ``--cache-dir``) or the problem's field.
        A task that fails later does not raise: its ``status`` is ``"error"`` and ``message``
        says why.

    Notes
    -----
    Results do not depend on how tasks are scheduled: a task is named by a hash of the
    problem's content, its overrides and its seed, and everything it computes follows from
    those. Checkpoints are written by the calling process, not by workers, so a resume works
    on a cluster whose workers do not share this machine's disk.

    Examples
    --------
    Two variants in this process (``n_jobs=2`` would use two workers; ``out=`` writes the
    dataset, its report and checkpoints):

    >>> import trajopt
    >>> ds = trajopt.sweep("rankine_circle_center", grid={"flow.v_max": [0.5, 0.6]})
    >>> ds["x_center_distance"].values.tolist(), ds["status"].values.tolist()
    ([26.0, 28.0], ['optimal', 'optimal'])
    """
    return run_sweep(problem_or_path, grid, seeds=seeds, n_jobs=n_jobs, backend=backend, scheduler=scheduler,
                     out=out, cache_dir=cache_dir, report=report, progress=progress, force=force).dataset
