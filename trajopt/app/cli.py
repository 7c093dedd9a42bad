"""The ``trajopt`` command: run a problem file, list the shipped ones, run benchmarks.

This module and :mod:`trajopt.app.report` are the face of the project: the one place that ties a
study (from the registry :data:`trajopt.problems.STUDIES`) to a solver (:func:`trajopt.solvers.solve`).

Exit codes of ``trajopt run``: 0 — solved and validated; 1 — the solver did not succeed
(status and message printed); 2 — bad input (one line on stderr naming the field);
3 — solved, but the closed-loop validation failed (the failed checks on stderr);
130 — interrupted (Ctrl-C): one line ``trajopt: interrupted`` on stderr, no report written.

Ctrl-C is taken by a watcher thread and raised in the main thread as ``KeyboardInterrupt`` at
the next Python instruction: the signal itself never lands in a thread running compiled code
(numba's parallel regions crash when it does), and long compiled searches run in chunks
(:func:`trajopt.solvers.grid.evaluate_in_chunks`) so the interrupt is seen within about a second.
"""

from __future__ import annotations

import _thread
import argparse
import json
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from trajopt.app.run import run_study
from trajopt.errors import ProblemValueError, TrajoptError, caused_by_interrupt

__all__ = ["main", "EXIT_OK", "EXIT_SOLVER", "EXIT_INPUT", "EXIT_VALIDATION", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_SOLVER, EXIT_INPUT, EXIT_VALIDATION = 0, 1, 2, 3
#: 128 + SIGINT, as shells report a process stopped by Ctrl-C
EXIT_INTERRUPTED = 130


def _fmt(value) -> str:
    """Numbers with ``:g``, sequences element by element."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    try:
        return f"{float(value):g}"
    except (TypeError, ValueError):
        return str(value)


def _check_out_dir(out: Path) -> None:
    """Refuse an output place that cannot hold a report before any work is done."""
    if out.exists() and not out.is_dir():
        raise ProblemValueError("--out", f"{out} exists and is not a directory")
    parent = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ProblemValueError("--out", f"cannot write under {parent}")


def _stage(text: str) -> None:
    """One line per stage of a run, on stdout (stderr carries only errors and progress bars)."""
    print(f"trajopt: {text}", flush=True)


def _set_aside(out: Path) -> None:
    """Move a previous report out of the way of a run that did not finish.

    Its ``result.json`` would otherwise look like the result of the run that just failed; it is
    kept, renamed ``<out>.previous``.
    """
    if (out / "result.json").exists():
        previous = out.with_name(out.name + ".previous")
        if previous.exists():
            import shutil

            shutil.rmtree(previous, ignore_errors=True)
        out.rename(previous)


def _run(args: argparse.Namespace) -> int:
    """``trajopt run``: progress bars as ``--quiet`` says, for this run only."""
    from trajopt import progress
    from trajopt.parallel import set_progress

    set_progress(not args.quiet)
    progress.set_enabled(not args.quiet)
    progress.set_log_lines(True)  # off a terminal: a line every 10 % or 30 s of long work
    try:
        return _run_file(args)
    finally:
        set_progress(True)
        progress.set_enabled(True)
        progress.set_log_lines(False)


def _run_file(args: argparse.Namespace) -> int:
    from trajopt.problems import load_problem, resolve_problem_file, study_of

    path = resolve_problem_file(args.file)
    problem = load_problem(path, args.set or [])
    out = Path(args.out) if args.out else Path("reports") / Path(str(args.file)).stem
    _check_out_dir(out)
    from trajopt.app.report import write_report  # matplotlib: only once the input is accepted

    if str(path) != str(args.file):
        print(f"using {path}", flush=True)
    options = {"n_jobs": args.n_jobs} if args.n_jobs is not None else {}
    try:
        _stage(f"solving {study_of(problem).name} ({path})")
        result = run_study(problem, args.method, validate=not args.no_validate, **options)
        _stage(f"writing the report to {out}")
        written = write_report(result, out, figures=study_of(problem).figures, problem_file=path,
                               overrides=args.set or [], method=(result.stats or {}).get("method"))
    except BaseException as exc:
        if not isinstance(exc, TrajoptError):  # bad input is refused before anything is touched
            _set_aside(out)
        raise
    print(f"{result.status.value}: {result.message}")
    if result.x:
        print("x = " + ", ".join(f"{k}={_fmt(v)}" for k, v in result.x.items()) + f"; objective = {_fmt(result.objective)}")
    print(f"wrote {written['html']}")
    if result.validation is not None and not result.validation.passed:
        for reason in result.validation.verdict.reasons():
            print(f"trajopt: validation failed: {reason}", file=sys.stderr)
        return EXIT_VALIDATION
    return EXIT_OK if result.success else EXIT_SOLVER


def _sweep(args: argparse.Namespace) -> int:
    """``trajopt sweep``: :func:`trajopt.app.sweep.run.run_sweep` with one stdout line per stage."""
    from trajopt import progress
    from trajopt.parallel import set_progress
    from trajopt.app.sweep.run import run_sweep

    set_progress(not args.quiet)
    progress.set_enabled(not args.quiet)
    progress.set_log_lines(True)  # off a terminal: a line every 10 % or 30 s of the variants
    try:
        out = Path(args.out) if args.out else Path("reports") / f"{Path(str(args.file)).stem}_sweep.nc"
        outcome = run_sweep(args.file, args.grid or [], seeds=args.seeds, n_jobs=args.n_jobs, backend=args.backend,
                            scheduler=args.scheduler, out=out, cache_dir=args.cache_dir or None,
                            report=False if args.no_report else None, progress=not args.quiet, on_stage=_stage,
                            force=args.force)
    finally:
        set_progress(True)
        progress.set_enabled(True)
        progress.set_log_lines(False)
    for overrides, message in outcome.failed:
        print(f"trajopt: sweep task failed: {' '.join(overrides)}: {message}", file=sys.stderr)
    counts: dict[str, int] = {}
    for row in outcome.rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    statuses = ", ".join(f"{n} {s}" for s, n in sorted(counts.items(), key=lambda kv: -kv[1]))
    print(f"wrote {outcome.written['dataset']} ({len(outcome.rows)} variants: {statuses}"
          + (f"; {outcome.resumed} from checkpoints" if outcome.resumed else "") + f"; {outcome.seconds:.1f} s)")
    if "report" in outcome.written:
        print(f"wrote {outcome.written['report']}")
    return EXIT_OK if not outcome.failed else EXIT_SOLVER


#: words a comment line may end on mid-sentence (the next line then continues the sentence)
_JOINING = frozenset("a an the of in on by to with and or for from at as into over under than".split())


def _first_comment(path: Path) -> str:
    """The first sentence of a file's leading comment block (which may run over several lines)."""
    import re

    lines = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("# ").strip()
        if not text:
            if lines:
                break  # a blank comment line ends the paragraph
            continue
        if lines and not re.search(r"[.!?:;,(]$", lines[-1]) and re.match(r"[A-Z][a-z]", text) \
                and lines[-1].split()[-1].lower() not in _JOINING:
            lines[-1] += "."  # an unpunctuated line before a capitalised one ends its sentence
            lines.append(text)
            break
        lines.append(text)
    text = " ".join(lines)
    m = re.search(r"(?<=[^\s.][.!?])\s+(?=[A-Z0-9(])", text)
    first = (text[:m.start()] if m else text).rstrip()
    return first + "." if first and first[-1] not in ".!?" else first


def _wrapped(text: str, indent: int) -> str:
    """``text`` wrapped at whole words to the terminal's width, continuation lines indented by ``indent``."""
    import shutil
    import textwrap

    width = max(60, shutil.get_terminal_size((100, 24)).columns)
    lines = textwrap.wrap(text, width=max(30, width - indent), break_long_words=False, break_on_hyphens=False)
    return ("\n" + " " * indent).join(lines)


def _list(args: argparse.Namespace) -> int:
    from trajopt.problems import STUDIES, problem_files

    width = max(len(name) for name in STUDIES)
    methods = max(len(", ".join(s.methods)) for s in STUDIES.values())
    print("studies:")
    for s in STUDIES.values():
        lead = f"  {s.name:{width}s}  methods: {', '.join(s.methods):{methods}s}  "
        print(lead + _wrapped(s.summary, len(lead)))
    files = problem_files()
    fwidth = max((len(name) for name in files), default=0)
    print("problem files:")
    for name, path in files.items():
        lead = f"  {name:{fwidth}s}  "
        print(lead + _wrapped(_first_comment(path), len(lead)))
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from trajopt.app import bench

    if args.table:
        from trajopt.app.bench.table import markdown_table

        if args.names or args.json:
            raise ProblemValueError("--table", "prints the table of a saved run; give no entry names and no --json")
        try:
            doc = json.loads(Path(args.table).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ProblemValueError("--table", f"cannot read a `trajopt bench --json` document from {args.table}: {exc}") from None
        if not isinstance(doc, dict) or not all(isinstance(v, dict) for v in doc.values()):
            raise ProblemValueError("--table", f"{args.table} is not a `trajopt bench --json` document")
        print(markdown_table(doc), end="")
        return EXIT_OK
    report = bench.run(args.names or None)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, entry in report.items():
            print(f"{name}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in entry.items()))
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    """``trajopt report``: rebuild run pages, combine runs into one index, or run the reproductions."""
    from trajopt import progress
    from trajopt.app.report.index import combine, rebuild
    from trajopt.parallel import set_progress

    progress.set_enabled(not args.quiet)
    set_progress(not args.quiet)
    try:
        if args.reproductions:
            if args.dirs:
                raise ProblemValueError("DIR", "give either run folders or --reproductions, not both")
            from trajopt.app.report.reproductions import run_reproductions

            out = Path(args.out) if args.out else Path("reports") / "reproductions"
            page, outcomes = run_reproductions(out, only=args.only or [], force=args.force,
                                               problems_dir=args.problems, targets_file=args.targets)
            print(f"wrote {page}")
            failed = [o for o in outcomes if o.state == "error"]
            for o in failed:
                print(f"trajopt: reproduction failed: {o.reproduction.name}: {o.message}", file=sys.stderr)
            return EXIT_SOLVER if failed else EXIT_OK
        if args.only or args.force or args.problems or args.targets:
            raise ProblemValueError("--only", "--only, --force, --problems and --targets go with --reproductions")
        if not args.dirs:
            raise ProblemValueError("DIR", "give one or more run folders (or --reproductions)")
        if len(args.dirs) == 1 and not args.out:
            print(f"wrote {rebuild(args.dirs[0])}")
            return EXIT_OK
        out = Path(args.out) if args.out else Path("reports") / "combined"
        _check_out_dir(out)
        print(f"wrote {combine(args.dirs, out)}")
        return EXIT_OK
    finally:
        progress.set_enabled(True)
        set_progress(True)


def _docs(args: argparse.Namespace) -> int:
    """``trajopt docs problem-files``: the problem-file reference, as markdown on stdout."""
    from trajopt.app.report.reference import problem_file_reference

    sys.stdout.write(problem_file_reference())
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
    r.add_argument("--quiet", action="store_true", help="no progress bars (stage lines and errors only)")
    r.set_defaults(func=_run)
    sw = sub.add_parser("sweep", help="solve a problem file over a grid of field values into one NetCDF dataset",
                        description="Solve and validate every combination of the swept values (and seeds) into one "
                        "NetCDF dataset and a report beside it. Exit 0 when every variant ran (a failed validation "
                        "is a result, in the dataset), 1 when a task raised (listed on stderr), 2 on bad input.")
    sw.add_argument("file", help="problem file (*.toml) or the name of one")
    sw.add_argument("--grid", action="append", metavar="FIELD=START:STOP:NUM",
                    help="a swept field: START:STOP:NUM (ends included) or a,b,c (repeatable)")
    sw.add_argument("--seeds", metavar="[FIELD=]START:STOP",
                    help="seeds for the study's seed field: START:STOP is range(START, STOP), or a,b,c")
    sw.add_argument("--n-jobs", type=int, dest="n_jobs", default=1, help="workers, -1 every core (capped at tasks and cores)")
    sw.add_argument("--backend", default="loky", help="loky (processes on this machine, the default) or dask")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: a running scheduler "
                    "(default: a LocalCluster of --n-jobs workers)")
    sw.add_argument("--cache-dir", dest="cache_dir", help="checkpoints (default <out without .nc>.tasks/): "
                    "finished variants are not recomputed")
    sw.add_argument("--out", help="NetCDF file (default reports/<file stem>_sweep.nc; the report goes beside it)")
    sw.add_argument("--no-report", dest="no_report", action="store_true", help="write the dataset only")
    sw.add_argument("--force", action="store_true", help="replace --out when it holds a different sweep "
                    "(another problem, grid or seeds); the same sweep is resumed without it")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=_sweep)
    rp = sub.add_parser("report", help="rebuild run reports from their folders, combine several, or run the reproductions")
    rp.add_argument("dirs", nargs="*", metavar="DIR", help="run folders written by `trajopt run`")
    rp.add_argument("--out", help="combined report folder (default reports/combined; reports/reproductions)")
    rp.add_argument("--reproductions", action="store_true",
                    help="run every problem file whose opening comment names a figure, and index target against measured")
    rp.add_argument("--only", action="append", metavar="PATTERN", help="with --reproductions: only these names (shell patterns)")
    rp.add_argument("--force", action="store_true", help="with --reproductions: rerun up-to-date runs too")
    rp.add_argument("--problems", metavar="DIR", help="with --reproductions: a folder of problem files (default: the shipped ones)")
    rp.add_argument("--targets", metavar="FILE", help="with --reproductions: a targets.md (default: the reference's, built in)")
    rp.add_argument("--quiet", action="store_true", help="no progress bars (stage lines and errors only)")
    rp.set_defaults(func=_report)
    dc = sub.add_parser("docs", help="print generated documentation (problem-files: the problem-file reference)")
    dc.add_argument("topic", choices=["problem-files"])
    dc.set_defaults(func=_docs)
    ls = sub.add_parser("list", help="list the studies and the shipped problem files")
    ls.set_defaults(func=_list)
    b = sub.add_parser("bench", help="run benchmark entries (all, or the named ones)")
    b.add_argument("names", nargs="*")
    b.add_argument("--json", action="store_true", help="print one JSON document keyed by entry name")
    b.add_argument("--table", metavar="FILE", help="print the markdown table of a saved `trajopt bench --json` run")
    b.add_argument("--compare", metavar="SAVED", help="run the entries of a saved `trajopt bench --json` run (or the "
                   "named ones) and compare each with it; exit 1 when one is slower at comparable load")
    b.add_argument("--against", metavar="OTHER", help="with --compare: compare with this second saved run instead of running")
    b.add_argument("--tolerance", type=float, metavar="T", help="with --compare: allowed slow-down, new/saved <= 1+T (0.2)")
    b.add_argument("--max-load", type=float, metavar="L", help="with --compare: loads both <= L are comparable (1.0)")
    b.add_argument("--load-margin", type=float, metavar="D", help="with --compare: loads within D are comparable (0.5)")
    b.add_argument("--normalise", action="store_true",
                   help="with --compare: judge entries with a same-run baseline on time / baseline, whatever the load")
    b.add_argument("--strict", action="store_true", help="with --compare: exit 1 also when an entry cannot be compared")

    def _bench_or_compare(args: argparse.Namespace) -> int:
        if args.compare is None:
            if args.against or args.tolerance is not None or args.max_load is not None or args.load_margin is not None \
                    or args.normalise or args.strict:
                raise ProblemValueError("--compare", "--against, --tolerance, --max-load, --load-margin, --normalise "
                                        "and --strict go with --compare")
            return _bench(args)
        from trajopt.app.bench.compare import command

        return command(args)

    b.set_defaults(func=_bench_or_compare)
    return p


@contextmanager
def _sigint_to_main() -> Iterator[None]:
    """Take Ctrl-C in a watcher thread and raise it in the main thread between instructions.

    SIGINT is blocked in the main thread (and so in every thread it starts later, such as
    numba's OpenMP workers) and waited for by one watcher thread, which calls
    :func:`_thread.interrupt_main`. Outside the main thread, or where signals cannot be masked,
    nothing changes.
    """
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set():
            if signal.sigtimedwait({signal.SIGINT}, 0.1) is not None:
                _thread.interrupt_main(signal.SIGINT)

    watcher = threading.Thread(target=watch, name="trajopt-sigint", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        stop.set()
        watcher.join()
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _ignore_further_interrupts(as_command: bool) -> None:
    """Once interrupted, the command is ending: a second Ctrl-C (or one still pending in another
    thread) must not turn exit 130 into a traceback or a death by SIGINT. Only for the command
    itself (``argv`` read from the command line), never for a caller of :func:`main`."""
    if as_command and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input exits 2 with a one-line error naming the field, Ctrl-C exits 130."""
    args = build_parser().parse_args(argv)
    try:
        with _sigint_to_main():
            return args.func(args)
    except KeyboardInterrupt:
        _ignore_further_interrupts(argv is None)
        print("trajopt: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`trajopt list | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (TrajoptError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"trajopt: error: {msg}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:
        if not caused_by_interrupt(exc):
            raise
        _ignore_further_interrupts(argv is None)
        print("trajopt: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
