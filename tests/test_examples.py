"""The examples in docs/examples run as a user runs them, from a folder outside the repository."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def test_the_tour_runs_as_a_script_and_draws_its_figure(tmp_path):
    run = subprocess.run([sys.executable, str(EXAMPLES / "tour.py")], cwd=tmp_path, capture_output=True, text=True,
                         env={**os.environ, "PYTHONSAFEPATH": "1", "MPLBACKEND": "Agg"}, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "design verdict: passed" in run.stdout
    assert (tmp_path / "tour-output" / "tour.png").stat().st_size > 10_000
    assert (tmp_path / "tour-output" / "v_max.nc").is_file()
