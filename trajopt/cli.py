"""The ``trajopt`` command: run a problem file, list the shipped ones, run benchmarks."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from trajopt.errors import TrajoptError

__all__ = ["main"]


def _fmt(value) -> str:
    """Numbers with ``:g``, sequences element by element."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    try:
        return f"{float(value):g}"
    except (TypeError, ValueError):
        return str(value)


def _run(args: argparse.Namespace) -> int:
    from problems import load_problem
    from problems.formation.validate import figures_for, validate
    from solvers import solve
    from trajopt.report import write_report

    problem = load_problem(args.file, args.set or [])
    options = {}
    if args.n_jobs is not None:
        options["n_jobs"] = args.n_jobs
    result = solve(problem, args.method, **options)
    if result.success and not args.no_validate:
        result = validate(result)
    out = Path(args.out) if args.out else Path("reports") / Path(str(args.file)).stem
    written = write_report(result, out, figures=figures_for(problem))
    print(f"{result.status.value}: {result.message}")
    if result.x:
        print("x = " + ", ".join(f"{k}={_fmt(v)}" for k, v in result.x.items()) + f"; objective = {_fmt(result.objective)}")
    print(f"wrote {written['html']}")
    return 0 if result.success else 1


def _list(args: argparse.Namespace) -> int:
    from problems import problem_files

    for name, path in problem_files().items():
        print(f"{name:32s} {path}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from trajopt import bench

    report = bench.run(args.names or None)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, entry in report.items():
            print(f"{name}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in entry.items()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="trajopt", description="Observability-based trajectory and sensor design.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="solve a problem file and write its report")
    r.add_argument("file", help="problem file (*.toml) or the name of a shipped one (see `trajopt list`)")
    r.add_argument("--out", help="output directory (default reports/<file stem>)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE", help="override a field (repeatable)")
    r.add_argument("--method", help="solver method (default: the file's solver.method)")
    r.add_argument("--n-jobs", type=int, dest="n_jobs", help="workers for method=parallel")
    r.add_argument("--no-validate", action="store_true", help="skip the closed-loop validation")
    r.set_defaults(func=_run)
    ls = sub.add_parser("list", help="list the shipped problem files")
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
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
