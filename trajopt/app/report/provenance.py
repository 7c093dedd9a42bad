"""Where a run came from: the problem file, its overrides, seeds and the software that ran it.

Written beside a report as ``run.json`` so a page can be rebuilt from the folder alone and a
reproduction run can tell whether it is up to date (same file content, same trajopt version).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["Provenance", "software_versions", "find_seeds", "file_digest", "source_commit", "PACKAGES", "INSTALLED_COMMIT"]

#: the commit a wheel was built from, inside the installed package (written by trajopt/_build/trajopt_build.py)
INSTALLED_COMMIT = "_source_commit.txt"

#: distribution name -> what the page calls it; trajopt's own dependencies first
PACKAGES: tuple[str, ...] = ("trajopt", "numpy", "scipy", "casadi", "numba", "xarray", "h5netcdf", "cvxpy",
                             "clarabel", "pyomo", "highspy", "scikit-fmm", "joblib", "matplotlib", "tqdm")


def software_versions(packages: Sequence[str] = PACKAGES) -> dict[str, str]:
    """Installed version of each distribution (``"not installed"`` when absent), and Python's.

    Read from the installed metadata, so nothing is imported.
    """
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def source_commit() -> str | None:
    """The git commit of the trajopt that ran (12 hex digits, ``+changes`` when its tracked files
    differ from it): read from the checkout for an editable install, else the commit recorded when
    the wheel was built (``trajopt/_source_commit.txt``); None when neither exists (installed from a
    source tree without git)."""
    package = Path(__file__).resolve().parents[2]
    root = package.parent
    if (root / ".git").exists():
        try:
            head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                  text=True, timeout=5, check=True).stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True, timeout=5).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            head = ""
        if head:
            return head + ("+changes" if dirty else "")
    recorded = package / INSTALLED_COMMIT
    if recorded.is_file():
        return recorded.read_text(encoding="utf-8").strip() or None
    return None


def find_seeds(table: Mapping[str, Any], prefix: str = "") -> dict[str, int]:
    """Every field named ``seed`` or ending in ``_seed`` in a (nested) problem table, by dotted path."""
    found: dict[str, int] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            found.update(find_seeds(value, path))
        elif (key == "seed" or str(key).endswith("_seed")) and isinstance(value, int) and not isinstance(value, bool):
            found[path] = value
    return found


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class Provenance:
    """The record written to ``run.json``.

    Attributes
    ----------
    problem_file : str or None
        The problem file that was read (None for a problem built in Python).
    problem_sha256 : str or None
        Its content hash: a reproduction run whose file is unchanged is up to date.
    overrides : list of str
        ``--set`` overrides applied to it, in order.
    seeds : dict
        Dotted field path -> seed, from the problem as solved.
    method : str or None
        The solver method used.
    versions : dict
        Software versions (:func:`software_versions`).
    commit : str or None
        The source checkout's git commit, when there is one.
    started, finished : str
        ISO 8601 times (UTC).
    figures : list of [caption, file name]
        The report's figures, in page order.
    """

    problem_file: str | None
    problem_sha256: str | None
    overrides: list[str]
    seeds: dict[str, int]
    method: str | None
    versions: dict[str, str]
    commit: str | None
    started: str
    finished: str
    figures: list[list[str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> "Provenance":
        """Read ``run.json``; missing keys (an older report) take empty values."""
        return cls(problem_file=doc.get("problem_file"), problem_sha256=doc.get("problem_sha256"),
                   overrides=list(doc.get("overrides", [])), seeds=dict(doc.get("seeds", {})),
                   method=doc.get("method"), versions=dict(doc.get("versions", {})), commit=doc.get("commit"),
                   started=str(doc.get("started", "")), finished=str(doc.get("finished", "")),
                   figures=[list(f) for f in doc.get("figures", [])])


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
