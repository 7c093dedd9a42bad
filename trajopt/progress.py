"""Progress on long work: tqdm bars with ETA on a terminal, one line per stage everywhere else.

Rules, the same for every command:

* a bar is drawn on stderr only when stderr is a terminal and progress is on (``--quiet``
  turns it off with :func:`set_enabled`);
* off a terminal (a log file, CI, a pipe) nothing is written on stderr except errors; the
  run's stages are one line each on stdout (:func:`stage`);
* a bar never changes a result: it only counts what the caller reports.

Use :func:`bar` where the work comes in countable pieces (candidates, missions, rounds) and
:func:`heartbeat` where it does not (a single compiled call or a mission with no per-iteration
hook): the heartbeat shows elapsed time only, since there is nothing to base an ETA on.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

__all__ = ["set_enabled", "enabled", "shown", "bar", "heartbeat", "stage"]

_STATE = {"enabled": True}


def set_enabled(on: bool) -> None:
    """Turn progress bars on (the default; drawn on a terminal only) or off (``--quiet``)."""
    _STATE["enabled"] = bool(on)


def enabled() -> bool:
    """Whether bars are on (they are still drawn only on a terminal)."""
    return _STATE["enabled"]


def shown(stream: TextIO | None = None) -> bool:
    """Whether a bar would be drawn now: progress on and ``stream`` (default stderr) a terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    try:
        return _STATE["enabled"] and bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


def bar(total: int | None, desc: str, *, unit: str = "it", **kwargs: Any):
    """A tqdm bar on stderr with ETA, disabled (a no-op) unless :func:`shown`.

    Parameters
    ----------
    total : int or None
        Expected count (None: unknown, no ETA).
    desc : str
        Label, e.g. ``"candidates"``.
    unit : str
        What one tick counts.
    **kwargs
        Passed to :class:`tqdm.tqdm` (e.g. ``postfix``).

    Returns
    -------
    tqdm.tqdm
        Use as a context manager; ``update(n)`` per finished piece.
    """
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not shown(), leave=False,
                dynamic_ncols=True, **kwargs)


@contextmanager
def heartbeat(desc: str, *, every: float = 1.0) -> Iterator[None]:
    """Show the elapsed time of a block that reports no progress of its own (terminal only).

    A daemon thread refreshes the line every ``every`` seconds; nothing is drawn off a terminal
    or when progress is off.
    """
    if not shown():
        yield
        return
    from tqdm import tqdm

    stop = threading.Event()
    line = tqdm(total=None, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True,
                bar_format="{desc}: {elapsed} elapsed")

    def tick() -> None:
        while not stop.wait(every):
            line.refresh()

    thread = threading.Thread(target=tick, name="trajopt-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        line.close()


def stage(text: str) -> None:
    """One line naming a stage of the work, on stdout (stderr carries only errors and bars)."""
    print(f"trajopt: {text}", flush=True)
