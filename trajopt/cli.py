"""The ``trajopt`` command: run a problem file, list the shipped ones, run benchmarks.

This module and :mod:`trajopt.report` are the face of the project: the one place that ties a
study (from the registry :data:`problems.STUDIES`) to a solver (:func:`solvers.solve`).

Exit codes of ``trajopt run``: 0 — solved and validated; 1 — the solver did not succeed
(status and message printed); 2 — bad input (one line on stderr naming the field);
3 — solved, but the closed-loop validation failed (the failed checks on stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from trajopt.errors import ProblemValueError, TrajoptError

__all__ = ["main", "run_study", "EXIT_OK", "EXIT_SOLVER", "EXIT_INPUT", "EXIT_VALIDATION"]

EXIT_OK, EXIT_SOLVER, EXIT_INPUT, EXIT_VALIDATION = 0, 1, 2, 3


def _fmt(value) -> str:
    """Numbers with ``:g``, sequences element by element."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    try:
        return f"{float(value):g}"
    except (TypeError, ValueError):
        return str(value)


def run_study(problem, method: str | None = None, *, validate: bool = True, **options):
    """Solve a problem with a method its study declares, then validate it in closed loop.

    Parameters
    ----------
    problem : a study's problem (see :data:`problems.STUDIES`)
    method : str, optional
        Default: the problem's ``solver.method``, else the study's first method.
    validate : bool
        Run the study's validation on a successful solve and attach its verdict (a failed
        verdict makes the status ``validation_failed``).
    **options
        Keyword options of the method's back-end.

    Returns
    -------
    solvers.Result
    """
    from problems import study_of
    from solvers import solve

    study = study_of(problem)
    if method is None:
        method = getattr(getattr(problem, "solver", None), "method", None) or study.methods[0]
    if method not in study.methods:
        raise ProblemValueError("solver.method", f"{method!r} does not apply to {study.name}; accepted: "
                                f"{', '.join(study.methods)}")
    result = solve(problem, method, **options)
    if validate and result.success:
        result = result.with_validation(study.validate(result))
    return result


def _check_out_dir(out: Path) -> None:
    """Refuse an output place that cannot hold a report before any work is done."""
    if out.exists() and not out.is_dir():
        raise ProblemValueError("--out", f"{out} exists and is not a directory")
    parent = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ProblemValueError("--out", f"cannot write under {parent}")


def _run(args: argparse.Namespace) -> int:
    from problems import load_problem, study_of
    from trajopt.report import write_report

    problem = load_problem(args.file, args.set or [])
    out = Path(args.out) if args.out else Path("reports") / Path(str(args.file)).stem
    _check_out_dir(out)
    options = {"n_jobs": args.n_jobs} if args.n_jobs is not None else {}
    result = run_study(problem, args.method, validate=not args.no_validate, **options)
    written = write_report(result, out, figures=study_of(problem).figures)
    print(f"{result.status.value}: {result.message}")
    if result.x:
        print("x = " + ", ".join(f"{k}={_fmt(v)}" for k, v in result.x.items()) + f"; objective = {_fmt(result.objective)}")
    print(f"wrote {written['html']}")
    if result.validation is not None and not result.validation.passed:
        for reason in result.validation.verdict.reasons():
            print(f"trajopt: validation failed: {reason}", file=sys.stderr)
        return EXIT_VALIDATION
    return EXIT_OK if result.success else EXIT_SOLVER


def _first_comment(path: Path) -> str:
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
        if line.strip():
            break
    return ""


def _list(args: argparse.Namespace) -> int:
    from problems import STUDIES, problem_files

    print("studies:")
    for s in STUDIES.values():
        print(f"  {s.name:22s} methods: {', '.join(s.methods):28s} {s.summary}")
    print("problem files:")
    for name, path in problem_files().items():
        print(f"  {name:30s} {_first_comment(path)}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from trajopt import bench

    report = bench.run(args.names or None)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, entry in report.items():
            print(f"{name}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in entry.items()))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="trajopt", description="Observability-based trajectory and sensor design.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="solve a problem file, validate it in closed loop and write its report")
    r.add_argument("file", help="problem file (*.toml) or the name of a shipped one (see `trajopt list`)")
    r.add_argument("--out", help="output directory (default reports/<file stem>)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE", help="override a field (repeatable)")
    r.add_argument("--method", help="solver method (default: the file's solver.method)")
    r.add_argument("--n-jobs", type=int, dest="n_jobs", help="workers, for the methods that take n_jobs")
    r.add_argument("--no-validate", action="store_true", help="skip the closed-loop validation")
    r.set_defaults(func=_run)
    ls = sub.add_parser("list", help="list the studies and the shipped problem files")
    ls.set_defaults(func=_list)
    b = sub.add_parser("bench", help="run benchmark entries (all, or the named ones)")
    b.add_argument("names", nargs="*")
    b.add_argument("--json", action="store_true", help="print one JSON document keyed by entry name")
    b.set_defaults(func=_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input exits 2 with a one-line error naming the field."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (TrajoptError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"trajopt: error: {msg}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
