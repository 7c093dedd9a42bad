"""The PEP 517 build backend of trajopt: setuptools', plus the source commit a wheel is built from.

A non-editable install (``pip install .`` from a clone) has no git checkout to ask at run time,
so the wheel carries ``trajopt/_source_commit.txt``: the commit (12 hex digits, ``+changes``
when tracked files differ from it), written into the source tree just before setuptools builds
the wheel and removed after. Outside a git checkout nothing is written and the run records no commit. Editable
installs read the checkout at run time (:func:`trajopt.app.report.provenance.source_commit`).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F401,F403 - every hook setuptools provides

#: where the commit is written (package data of ``trajopt``; ignored by git)
COMMIT_FILE = Path(__file__).resolve().parents[1] / "_source_commit.txt"


def checkout_commit(root: Path) -> str | None:
    """``git rev-parse --short=12 HEAD`` of ``root``, ``+changes`` when its tracked files differ; None
    when ``root`` is not a git checkout (or git is missing)."""
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+changes" if dirty else "") if head else None


def record_commit(target: Path = COMMIT_FILE) -> str | None:
    """Write the checkout's commit to ``target`` (removing a stale one when there is no checkout)."""
    commit = checkout_commit(target.parents[1])
    if commit is None:
        target.unlink(missing_ok=True)
    else:
        target.write_text(commit + "\n", encoding="utf-8")
    return commit


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    """setuptools' ``build_wheel``, after :func:`record_commit`; the file is removed from the source
    tree afterwards (a checkout reads its commit from git)."""
    record_commit()
    try:
        return _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)
    finally:
        COMMIT_FILE.unlink(missing_ok=True)
