"""Progress on long work: tqdm bars with ETA on a terminal, one line per stage everywhere else.

Rules, the same for every command:

* a bar is drawn on stderr only when stderr is a terminal and progress is on (``--quiet``
  turns it off with :func:`set_enabled`);
* off a terminal (a log file, CI, a pipe) nothing is written on stderr except errors; the
  run's stages are one line each on stdout (:func:`stage`), and where the command line has
  turned log lines on (:func:`set_log_lines`), a counted piece of work prints a line on stdout
  every 10 % of it or every 30 s, with the elapsed time and an estimate of what is left
  (:class:`LogLines`);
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

__all__ = ["set_enabled", "enabled", "shown", "bar", "heartbeat", "stage", "set_log_lines", "log_lines", "LogLines"]

_STATE = {"enabled": True, "log": False}


def set_log_lines(on: bool) -> None:
    """Print progress lines on stdout off a terminal (the command line turns it on; a library
    caller's scripts stay quiet)."""
    _STATE["log"] = bool(on)


def log_lines() -> bool:
    """Whether a counted piece of work off a terminal prints progress lines now."""
    return _STATE["enabled"] and _STATE["log"]


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, sec = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {sec:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class LogLines:
    """A progress counter that prints ``trajopt: <desc> 120/400 (30 %), 1 min 12 s elapsed, about
    2 min 48 s left`` on stdout at every 10 % of ``total`` and at least every ``every`` seconds
    (when updated), once the work has taken ``after`` seconds (short work prints nothing); it
    stands in for a tqdm bar (``update``, ``close``, a context manager).

    Parameters
    ----------
    total : int or float or None
        Expected count (None: no percentage, time-based lines only).
    desc : str
        What is counted, e.g. ``"missions"``.
    initial : int
        Pieces already done (a resumed sweep's checkpoints), left out of the estimate.
    every : float
        Longest time between two lines, seconds.
    after : float
        No line before this many seconds of work.
    """

    def __init__(self, total: float | None, desc: str, *, initial: float = 0, every: float = 30.0,
                 after: float = 10.0, clock=None, stream: TextIO | None = None) -> None:
        import time

        self.total, self.desc, self.n, self.every, self.after = total, desc, initial, every, after
        self._clock = clock or time.monotonic
        self._start = self._last = self._clock()
        self._initial = initial
        self._stream = stream
        self._next_tenth = self._tenth(initial) + 1

    def _tenth(self, n: float) -> int:
        return int(10 * n / self.total) if self.total else 0

    def update(self, n: float = 1) -> None:
        self.n += n
        now = self._clock()
        crossed = bool(self.total) and self._tenth(self.n) >= self._next_tenth
        if now - self._start < self.after:
            return
        if crossed or now - self._last >= self.every:
            self._next_tenth = self._tenth(self.n) + 1
            self._last = now
            print(f"trajopt: {self.line(now)}", file=self._stream or sys.stdout, flush=True)

    def line(self, now: float | None = None) -> str:
        """The progress line at time ``now``."""
        elapsed = (self._clock() if now is None else now) - self._start
        shown = f"{self.n:g}/{self.total:g} ({100 * self.n / self.total:.0f} %)" if self.total else f"{self.n:g}"
        text = f"{self.desc} {shown}, {_duration(elapsed)} elapsed"
        done = self.n - self._initial
        if self.total and done > 0 and self.n < self.total:
            text += f", about {_duration(elapsed * (self.total - self.n) / done)} left"
        return text

    def set_postfix(self, *args: Any, **kwargs: Any) -> None:  # tqdm's, for callers that set one
        pass

    set_postfix_str = set_postfix
    refresh = set_postfix

    def close(self) -> None:
        pass

    def __enter__(self) -> "LogLines":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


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
    if not shown() and log_lines():
        return LogLines(total, desc)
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
