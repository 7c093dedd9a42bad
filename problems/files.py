"""The shipped problem files and how a name resolves to one (``trajopt run NAME``).

A leaf module: the study packages and the registry both read it.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PROBLEM_DIR", "problem_files", "resolve_problem_file"]

#: the folder of the problem files installed with trajopt
PROBLEM_DIR = Path(__file__).resolve().parent


def problem_files(cwd: str | Path | None = None) -> dict[str, Path]:
    """The problem files a name can refer to, by name.

    Files in ``./problems/`` of the current directory (``cwd``) come first: a user who edits a
    checkout's problem file and runs it by name gets the edited file; the files installed with
    trajopt fill in the other names.
    """
    files = {p.stem: p for p in sorted(PROBLEM_DIR.glob("*.toml"))}
    local = Path.cwd() / "problems" if cwd is None else Path(cwd) / "problems"
    if local.is_dir() and local.resolve() != PROBLEM_DIR:
        files.update({p.stem: p for p in sorted(local.glob("*.toml"))})
    return dict(sorted(files.items()))


def resolve_problem_file(path: str | Path) -> Path:
    """The file ``load_problem`` reads for ``path``: the path itself, else a problem file's name.

    Raises
    ------
    ProblemValueError
        Field ``file``: a bare name (no folder, no suffix) that is neither a file nor a problem
        file's name, with the closest names (``did you mean ...?``).
    """
    p = Path(path)
    if not p.exists() and p.suffix == "":
        names = problem_files()
        found = names.get(str(path))
        if found is not None:
            return found
        if p.parent == Path("."):
            import difflib

            from trajopt.errors import ProblemValueError

            close = difflib.get_close_matches(str(path), list(names), n=3, cutoff=0.6)
            hint = f"did you mean {' or '.join(map(repr, close))}? " if close else ""
            raise ProblemValueError("file", f"no such problem file or name: {path}; {hint}(trajopt list shows the names)")
    return p
