"""A sweep's checkpoints: one small JSON file per finished task, written by the client.

The client (the process that runs the sweep) writes each task's row as its result arrives,
never the worker: on a Dask cluster of several machines a worker's disk is not the client's,
and a checkpoint written there would be lost to a resume. Each file is written to a temporary
name and renamed into place, so a sweep killed at any moment (even by SIGKILL) leaves only
complete checkpoints; the rerun loads them and computes only the missing tasks.

A checkpoint is named by its task's key (:func:`trajopt.app.sweep.plan.task_key`: the problem's
content, the overrides and the seed), so an edited problem file or a different override never
picks up a stale row.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from trajopt.errors import ProblemValueError

__all__ = ["CheckpointStore"]


class CheckpointStore:
    """Checkpoints of finished tasks in ``folder``, one ``<key>.json`` each.

    Parameters
    ----------
    folder : path
        Created on first use; refused (naming ``where``) if it is a file or not writable.
    where : str
        The option that named the folder, for refusals (``--cache-dir``).
    """

    def __init__(self, folder: str | Path, where: str = "--cache-dir") -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise ProblemValueError(where, f"{self.folder} exists and is not a directory")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ProblemValueError(where, f"cannot create {self.folder}: {exc.strerror}") from None
        if not os.access(self.folder, os.W_OK | os.X_OK):
            raise ProblemValueError(where, f"cannot write under {self.folder}")

    def path(self, key: str) -> Path:
        """Where the checkpoint of task ``key`` lives."""
        return self.folder / f"{key}.json"

    def load(self, key: str) -> dict[str, Any] | None:
        """The row of a finished task, or None if it has not finished (or its file is unreadable)."""
        try:
            doc = json.loads(self.path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return doc.get("row") if isinstance(doc, dict) and doc.get("key") == key else None

    def save(self, key: str, row: dict[str, Any], describe: dict[str, Any] | None = None) -> Path:
        """Write a task's row atomically (temporary file, then rename); ``describe`` is kept for readers."""
        target = self.path(key)
        fd, tmp = tempfile.mkstemp(prefix=f".{key[:16]}.", suffix=".tmp", dir=self.folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump({"key": key, "task": describe or {}, "row": row}, fh, indent=1)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return target

    def finished(self) -> list[Path]:
        """Every checkpoint file in the folder."""
        return sorted(self.folder.glob("*.json"))
