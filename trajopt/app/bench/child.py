"""``python -m trajopt.app.bench.child NAME``: run one benchmark entry and print its report as JSON.

``trajopt bench`` runs every entry this way, one fresh interpreter each, so that an entry's time
does not depend on what ran before it: in one process, the OpenMP threads an earlier entry left
spinning (IPOPT's, numba's) slowed a later entry on this 2-core machine by 1.3–1.6× (``rheotaxis``
after ``rhc_solve``: 0.39 s against 0.23 s alone).
"""

from __future__ import annotations

import json
import subprocess
import sys

__all__ = ["run_in_child"]


def run_in_child(name: str) -> dict:
    """The report of entry ``name`` (:func:`trajopt.app.bench.core.run_entry`) run in a fresh interpreter.

    An entry registered outside :mod:`trajopt.app.bench` (by a test or a user's script, which a
    fresh interpreter would not know) runs in this process.

    Raises
    ------
    RuntimeError
        The child failed; the message is its last line of standard error.
    KeyboardInterrupt
        The child was interrupted (Ctrl-C reaches it too).
    """
    from trajopt.app.bench.core import REGISTRY, run_entry

    if not getattr(REGISTRY.get(name), "__module__", "").startswith("trajopt.app.bench."):
        return run_entry(name)
    proc = subprocess.run([sys.executable, "-m", "trajopt.app.bench.child", name], capture_output=True, text=True)
    if proc.returncode in (-2, 130) or proc.stderr.rstrip().endswith("KeyboardInterrupt"):
        raise KeyboardInterrupt
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        raise RuntimeError(f"entry {name}: {last}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    from trajopt.app import bench  # registers the entries
    from trajopt.app.bench.core import run_entry

    (name,) = argv
    if name not in bench.available():
        print(f"unknown benchmark {name}", file=sys.stderr)
        return 2
    print(json.dumps(run_entry(name)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
