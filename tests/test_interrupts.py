"""Ctrl-C stops a run cleanly: exit 130, the one line ``trajopt: interrupted``, no report.

The child is started in its own session with Python's default SIGINT handler (what a user's
terminal gives it) and the signal goes to its whole process group, as Ctrl-C does, once the run
says it is solving.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trajopt.app.cli import EXIT_INTERRUPTED, main


def _default_sigint() -> None:
    """In the child before it starts Python: SIGINT's default action, as a terminal gives it. A
    test run started in the background by a non-interactive shell inherits SIGINT ignored, and
    Python keeps an ignored SIGINT ignored, so without this the child would never see Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(args: list[str], *, after: float, timeout: float = 90.0) -> subprocess.CompletedProcess:
    proc = subprocess.Popen([sys.executable, "-m", "trajopt.app.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_default_sigint)
    lines = []
    try:
        deadline = time.monotonic() + timeout
        for line in proc.stdout:  # wait until it is solving
            lines.append(line)
            if line.startswith("trajopt: solving"):
                break
            assert time.monotonic() < deadline, "the run never started solving"
        time.sleep(after)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, "".join(lines) + out, err)


#: Fig 5.6's map on a finer centre-distance axis: several seconds of compiled work on 2 cores
LONG_MAP = ["rankine_circle_map", "--no-validate", "--set", "decision.center_distance={start=0.0, stop=80.0, num=400}"]


def _assert_clean_interrupt(done: subprocess.CompletedProcess) -> None:
    assert done.returncode == EXIT_INTERRUPTED, (done.returncode, done.stderr[-2000:])
    assert done.stderr.strip().splitlines() == ["trajopt: interrupted"], done.stderr[-2000:]


def test_ctrl_c_during_a_compiled_grid_solve(tmp_path):
    """A map of several seconds in numba's parallel kernel: no segfault, exit 130."""
    out = tmp_path / "map"
    done = _interrupt(["run", *LONG_MAP, "--out", str(out)], after=1.5)
    _assert_clean_interrupt(done)
    assert not out.exists()
    assert not list(tmp_path.glob(".map.tmp-*")), "no half-written report folder is left"


def test_ctrl_c_during_the_parallel_method(tmp_path):
    out = tmp_path / "map"
    done = _interrupt(["run", *LONG_MAP, "--method", "parallel", "--out", str(out)], after=1.5)
    _assert_clean_interrupt(done)
    assert not out.exists()


def test_ctrl_c_during_a_monte_carlo_keeps_no_stale_report(tmp_path):
    """A previous report in the target folder is set aside: nothing there looks like this run."""
    out = tmp_path / "mc"
    out.mkdir()
    (out / "result.json").write_text(json.dumps({"status": "optimal", "from": "an earlier run"}))
    done = _interrupt(["run", "adaptive_montecarlo", "--out", str(out), "--set", "montecarlo.missions=6",
                       "--set", f'solver.cache_dir="{tmp_path / "cache"}"'], after=3.0)
    _assert_clean_interrupt(done)
    assert not (out / "result.json").exists()
    assert json.loads((tmp_path / "mc.previous" / "result.json").read_text())["from"] == "an earlier run"


def test_interrupt_in_process_returns_130_with_one_line(monkeypatch, capsys, tmp_path):
    import trajopt.app.cli as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_study", interrupted)
    code = main(["run", "rankine_circle_center", "--out", str(tmp_path / "r")])
    assert code == EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err.strip().splitlines() == ["trajopt: interrupted"]
    assert not (tmp_path / "r").exists()


def test_interrupt_seen_through_a_compiled_call_is_an_interrupt(monkeypatch, capsys, tmp_path):
    """An interrupt that lands in compiled code surfaces as SystemError caused by it."""
    import trajopt.app.cli as cli

    def interrupted(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("returned a result with an exception set") from exc

    monkeypatch.setattr(cli, "run_study", interrupted)
    assert main(["run", "rankine_circle_center", "--out", str(tmp_path / "r")]) == EXIT_INTERRUPTED
    assert capsys.readouterr().err.strip() == "trajopt: interrupted"


def test_other_errors_are_not_taken_for_interrupts(monkeypatch, tmp_path):
    import trajopt.app.cli as cli

    def broken(*args, **kwargs):
        raise SystemError("a real bug")

    monkeypatch.setattr(cli, "run_study", broken)
    with pytest.raises(SystemError, match="a real bug"):
        main(["run", "rankine_circle_center", "--out", str(tmp_path / "r")])


def test_workers_started_under_the_ctrl_c_watcher_keep_sigint_blocked(tmp_path):
    """Loky workers inherit the blocked SIGINT of the command's main thread, so a Ctrl-C sent
    to the process group never meets a worker still importing (no traceback): Python 3.11's
    resource tracker would unblock it (see :func:`trajopt.parallel.start_resource_tracker`).
    Deterministic: the masks are read, nothing is timed."""
    code = """
import json, pathlib, signal, threading
from trajopt.app.cli import _sigint_to_main
from trajopt.parallel import parallel_map

def blocked(status):
    return int(next(l.split()[1] for l in status.splitlines() if l.startswith("SigBlk")), 16) >> (signal.SIGINT - 1) & 1

with _sigint_to_main():
    status = parallel_map(pathlib.Path.read_text, [pathlib.Path("/proc/self/status")] * 4, n_jobs=2, backend="loky")
    main = pathlib.Path(f"/proc/self/task/{threading.get_native_id()}/status").read_text()
    print(json.dumps({"workers": [blocked(s) for s in status], "main": blocked(main)}))
"""
    if not Path("/proc/self/status").exists():
        pytest.skip("reads signal masks from /proc")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got == {"workers": [1, 1, 1, 1], "main": 1}
