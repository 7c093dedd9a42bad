"""``trajopt report --reproductions``: run every reproduction problem file and index the results.

A problem file is a reproduction when its opening comment names the figures it reproduces
(``# Fig 5.4: ...``, see :mod:`trajopt.app.report.targets`). Each one is solved, validated and
written to ``OUT/<file stem>/`` like ``trajopt run``; ``OUT/index.html`` puts every figure's
target from the reference beside the run's measured checks and its verdict.

Two outcomes are counted apart (:func:`reproduction_word`): the *design verdict* (the run's
``result.json["validation"]``: the design flies as claimed) and the *reproduction record*
(``result.json["reproduction"]``: the reference's claims, each ``holds`` or not). A run whose
design passes but one of whose claims does not hold is "not reproduced", not a pass; the index
lists, per file, every claim and whether it holds.

The work is long (the Monte Carlo alone is hundreds of missions), so it resumes: a run folder
whose ``run.json`` records the same problem-file content (SHA-256) and the same trajopt version
is up to date and not run again (``force=True`` reruns everything). Each run is written
atomically, so an interrupted pass leaves only complete runs behind.
"""

from __future__ import annotations

import fnmatch
import html
import json
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from trajopt import progress
from trajopt.errors import ProblemValueError, TrajoptError, caused_by_interrupt
from trajopt.app.report.index import index_page
from trajopt.app.report.page import number, read_run, verdict_word
from trajopt.app.report.provenance import file_digest, software_versions
from trajopt.app.report.targets import Target, figures_of, load_targets, targets_for

__all__ = ["Reproduction", "reproduction_files", "up_to_date", "run_reproductions", "Outcome", "reproduction_word",
           "count_outcomes", "REPRODUCED", "NOT_REPRODUCED", "NO_CLAIM"]


@dataclass(frozen=True)
class Reproduction:
    """A reproduction problem file: its name, path and the figures its opening comment names."""

    name: str
    path: Path
    figures: tuple[str, ...]


#: the state of a reproduction no pass has run yet
NOT_RUN = "not run yet"
#: every claim of the run's reproduction record holds
REPRODUCED = "reproduced"
#: at least one claim of the record does not hold
NOT_REPRODUCED = "not reproduced"
#: the run's record is empty or absent (the study checks no claim of the reference for it)
NO_CLAIM = "no claim checked"


def reproduction_word(result: dict) -> str:
    """:data:`REPRODUCED`, :data:`NOT_REPRODUCED` or :data:`NO_CLAIM`, from a run's ``result.json``.

    Only the reproduction record decides it; the design verdict is read apart
    (:func:`trajopt.app.report.page.verdict_word`).
    """
    claims = result.get("reproduction") or []
    if not claims:
        return NO_CLAIM
    return REPRODUCED if all(c.get("holds") is True for c in claims) else NOT_REPRODUCED


@dataclass(frozen=True)
class Outcome:
    """What became of one reproduction: ``ran``, ``up to date`` (not rerun), ``error``, or — for a
    file this pass did not select — ``earlier pass`` or :data:`NOT_RUN`."""

    reproduction: Reproduction
    state: str
    message: str = ""


def reproduction_files(problems_dir: str | Path | None = None, only: Sequence[str] = ()) -> list[Reproduction]:
    """The reproduction files, by name.

    Parameters
    ----------
    problems_dir : path, optional
        Where to look (default: the problem files ``trajopt list`` shows).
    only : sequence of str
        Keep the files whose name matches any of these shell patterns (``rankine_*``) or names.

    Raises
    ------
    trajopt.errors.ProblemValueError
        Field ``--only``: a pattern matches no reproduction file.
    """
    if problems_dir is None:
        from trajopt.problems import problem_files

        files = problem_files()
    else:
        d = Path(problems_dir)
        if not d.is_dir():
            raise ProblemValueError("--problems", f"{d} is not a folder of problem files")
        files = {p.stem: p for p in sorted(d.glob("*.toml"))}
    found = [Reproduction(n, p, tuple(figures_of(p))) for n, p in sorted(files.items())]
    found = [r for r in found if r.figures]
    for pattern in only:
        if not any(fnmatch.fnmatchcase(r.name, pattern) for r in found):
            raise ProblemValueError("--only", f"{pattern!r} matches no reproduction file; accepted: "
                                    f"{', '.join(r.name for r in found)}")
    if only:
        found = [r for r in found if any(fnmatch.fnmatchcase(r.name, p) for p in only)]
    return found


def up_to_date(folder: Path, path: Path) -> bool:
    """Whether ``folder`` holds a complete run of ``path`` as it is now, by this trajopt version."""
    try:
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (run.get("problem_sha256") == file_digest(path) and not run.get("overrides")
            and run.get("versions", {}).get("trajopt") == software_versions(("trajopt",))["trajopt"]
            and (folder / "index.html").is_file())


def _solve_and_write(rep: Reproduction, folder: Path) -> None:
    """Solve, validate and write one reproduction (as ``trajopt run FILE --out folder``)."""
    from trajopt.problems import load_problem, study_of
    from trajopt.app.run import run_study
    from trajopt.app.report.provenance import now
    from trajopt.app.report.writer import write_report

    started = now()
    problem = load_problem(rep.path)
    result = run_study(problem)
    write_report(result, folder, figures=study_of(problem).figures, problem_file=rep.path,
                 method=(result.stats or {}).get("method"), started=started)


def _checks_cell(validation: dict | None) -> str:
    if not validation:
        return "<span class='muted'>not validated</span>"
    items = []
    for c in validation.get("checks", []):
        word = "passed" if c.get("passed") else "FAILED"
        op = {"at_most": "≤", "at_least": "≥"}.get(c.get("kind"), "")
        bound = f" ({op} {number(c.get('tolerance'))})" if op else ""
        items.append(f"<li class='{'passed' if c.get('passed') else 'failed'}'>{html.escape(str(c.get('name')))} = "
                     f"{html.escape(number(c.get('value')))}{html.escape(bound)}: {word}</li>")
    return "<ul>" + "".join(items) + "</ul>"


def _claims_cell(claims: Sequence[dict] | None) -> str:
    """Every claim of a reproduction record: figure, claim, holds or not, measured and tolerance."""
    if not claims:
        return f"<span class='muted'>{NO_CLAIM}</span>"
    items = []
    for c in claims:
        ok = c.get("holds") is True
        measured = c.get("measured")
        shown = (", ".join(f"{k} = {number(v)}" for k, v in measured.items()) if isinstance(measured, dict)
                 else number(measured))
        items.append(f"<li class='{'passed' if ok else 'failed'}'>Fig {html.escape(str(c.get('figure')))}: "
                     f"{html.escape(str(c.get('claim')))}: <b>{'holds' if ok else 'does not hold'}</b> "
                     f"(measured {html.escape(shown)}; tolerance {html.escape(str(c.get('tolerance')))})</li>")
    return "<ul>" + "".join(items) + "</ul>"


def _row(outcome: Outcome, out: Path, targets: list[Target]) -> dict[str, str]:
    rep = outcome.reproduction
    rows = targets_for(list(rep.figures), targets)
    target_cell = "".join(f"<p><b>Fig {html.escape(t.figure)}</b>: {html.escape(t.must_hold)}</p>" for t in rows) \
        or "<span class='muted'>no target row in the reference</span>"
    folder = out / rep.name
    cells = {"problem file": html.escape(rep.name), "figure": html.escape(", ".join(rep.figures)), "target": target_cell}
    if (folder / "result.json").is_file() and outcome.state != "error":
        run = read_run(folder)
        v = run.result.get("validation")
        word = verdict_word(v)
        cells["problem file"] = f"<a href='{html.escape(rep.name)}/index.html'>{html.escape(rep.name)}</a>"
        cells["measured (verdict's checks)"] = _checks_cell(v)
        cells["pass/fail"] = f"<b class='{'passed' if word == 'passed' else 'failed'}'>{'pass' if word == 'passed' else 'FAIL'}</b>" \
            + f" <span class='muted'>({html.escape(str(run.result.get('status')))})</span>"
        repro = reproduction_word(run.result)
        cells["claims (reproduction record)"] = _claims_cell(run.result.get("reproduction"))
        cells["reproduced"] = (f"<b class='failed'>{NOT_REPRODUCED.upper()}</b>" if repro == NOT_REPRODUCED
                               else f"<b class='passed'>{REPRODUCED}</b>" if repro == REPRODUCED
                               else f"<span class='muted'>{NO_CLAIM}</span>")
    elif outcome.state == NOT_RUN:
        cells["measured (verdict's checks)"] = "<span class='muted'>not run yet</span>"
        cells["pass/fail"] = "<span class='muted'>—</span>"
        cells["claims (reproduction record)"] = "<span class='muted'>not run yet</span>"
        cells["reproduced"] = "<span class='muted'>—</span>"
    else:
        cells["measured (verdict's checks)"] = f"<span class='failed'>{html.escape(outcome.message or 'not run')}</span>"
        cells["pass/fail"] = "<b class='failed'>FAIL</b> <span class='muted'>(error)</span>"
        cells["claims (reproduction record)"] = "<span class='muted'>—</span>"
        cells["reproduced"] = "<span class='muted'>—</span>"
    cells["this pass"] = html.escape(outcome.state)
    prov = read_run(folder).provenance if (folder / "result.json").is_file() and outcome.state != "error" else None
    cells["run at"] = (html.escape(f"{prov.finished} ({prov.commit or 'no git checkout'})") if prov is not None
                       else "<span class='muted'>—</span>")
    return cells


def write_index(outcomes: Sequence[Outcome], out: Path, targets: list[Target]) -> Path:
    """``out/index.html``: one row per reproduction (written via a temporary file)."""
    rows = [_row(o, out, targets) for o in outcomes]
    counts = count_outcomes(outcomes, out)
    waiting = counts[NOT_RUN]
    intro = (f"<p>{counts['design passed']} of {len(rows)} reproductions pass the design verdict"
             + (f" ({waiting} not run yet)" if waiting else "")
             + f"; {counts[REPRODUCED]} reproduce every claim they check, {counts[NOT_REPRODUCED]} not reproduced "
             f"(a claim of the reference does not hold), {counts[NO_CLAIM]} check no claim; "
             f"{counts['design failed']} design failures, {counts['error']} errors. "
             "Each row: the figure's target from the reference, the run's measured checks with their tolerances and "
             "the design verdict, and apart from it the reproduction record: each claim, whether it holds, measured "
             "against its tolerance. A run is redone only when its problem file or the trajopt version changed "
             "(<code>trajopt report --reproductions --force</code> redoes every one).</p>")
    staged = out / ".index.html.tmp"
    staged.write_text(index_page("trajopt reproductions", rows, intro), encoding="utf-8")
    staged.replace(out / "index.html")
    return out / "index.html"


def count_outcomes(outcomes: Sequence[Outcome], out: Path) -> dict[str, int]:
    """How many reproductions, of those with a run in ``out``, pass or fail the design verdict
    (``"design passed"``, ``"design failed"``) and are :data:`REPRODUCED`, :data:`NOT_REPRODUCED`
    or check :data:`NO_CLAIM`; and how many are ``"error"`` or :data:`NOT_RUN`. A design failure
    and a claim that does not hold are counted apart: one run can be both."""
    counts = dict.fromkeys(("design passed", "design failed", REPRODUCED, NOT_REPRODUCED, NO_CLAIM, "error", NOT_RUN), 0)
    for o in outcomes:
        folder = Path(out) / o.reproduction.name
        if o.state == "error":
            counts["error"] += 1
        elif o.state == NOT_RUN or not (folder / "result.json").is_file():
            counts[NOT_RUN] += 1
        else:
            result = read_run(folder).result
            counts["design passed" if verdict_word(result.get("validation")) == "passed" else "design failed"] += 1
            counts[reproduction_word(result)] += 1
    return counts


def run_reproductions(out: str | Path, *, only: Sequence[str] = (), force: bool = False,
                      problems_dir: str | Path | None = None, targets_file: str | Path | None = None,
                      solve: Callable[[Reproduction, Path], None] = _solve_and_write) -> tuple[Path, list[Outcome]]:
    """Run the reproductions (those not up to date) and write their index page.

    Parameters
    ----------
    out : path
        Folder of the index page and of one run folder per reproduction.
    only : sequence of str
        Name patterns (see :func:`reproduction_files`).
    force : bool
        Rerun up-to-date reproductions too.
    problems_dir : path, optional
        Folder of problem files (default: the shipped ones).
    targets_file : path, optional
        A ``targets.md`` to read the targets from (default: :data:`trajopt.app.report.targets.BUILTIN`).
    solve : callable
        ``solve(reproduction, folder)`` writes one run folder (replaced in tests).

    Returns
    -------
    (Path, list of Outcome)
        The index page, and what became of each reproduction.
    """
    targets = load_targets(targets_file)
    reps = reproduction_files(problems_dir, only)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ProblemValueError("--out", f"{out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    outcomes: list[Outcome] = []
    for i, rep in enumerate(reps, 1):
        folder = out / rep.name
        label = f"reproduction {i}/{len(reps)}: {rep.name} (Fig {', '.join(rep.figures)})"
        if not force and up_to_date(folder, rep.path):
            progress.stage(f"{label}: up to date")
            outcomes.append(Outcome(rep, "up to date"))
            continue
        progress.stage(label)
        try:
            solve(rep, folder)
        except Exception as exc:  # recorded, and the other reproductions still run
            if caused_by_interrupt(exc):  # Ctrl-C inside compiled code surfaces as a SystemError
                raise
            _discard(folder)
            message = str(exc) if isinstance(exc, TrajoptError) else f"{type(exc).__name__}: {exc}"
            outcomes.append(Outcome(rep, "error", message))
            progress.stage(f"{rep.name}: error: {message}")
            continue
        outcomes.append(Outcome(rep, "ran"))
        write_index(_with_others(outcomes, problems_dir, out), out, targets)  # an interrupted pass still has an index
    return write_index(_with_others(outcomes, problems_dir, out), out, targets), outcomes


def _with_others(outcomes: list[Outcome], problems_dir: str | Path | None, out: Path) -> list[Outcome]:
    """Every reproduction, in name order: this pass's outcomes, and for the files it did not select
    the run an earlier pass left in ``out`` (or "not run yet")."""
    done = {o.reproduction.name: o for o in outcomes}
    rows = []
    for rep in reproduction_files(problems_dir):
        if rep.name in done:
            rows.append(done[rep.name])
        elif (out / rep.name / "result.json").is_file():
            rows.append(Outcome(rep, "earlier pass" if up_to_date(out / rep.name, rep.path)
                                else "earlier pass; file or version changed since"))
        else:
            rows.append(Outcome(rep, NOT_RUN))
    return rows


def _discard(folder: Path) -> None:
    """Remove an earlier run folder that the failed rerun would otherwise leave looking current."""
    if folder.exists():
        trash = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=folder.parent))
        folder.rename(trash / folder.name)
        shutil.rmtree(trash, ignore_errors=True)

