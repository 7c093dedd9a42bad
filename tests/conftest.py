"""Test-suite settings.

* The tests import trajopt as installed (``pip install .``, or ``pip install -e .`` to work on
  it): the checkout's own folder is taken off ``sys.path``, where ``python -m pytest`` puts it,
  so that ``trajopt.problems`` and ``trajopt.solvers`` resolve as a user's install does. The
  interpreters the tests start (``python -m trajopt.app.cli ...``, ``python -c ...``) get
  ``PYTHONSAFEPATH=1`` for the same reason: their working folder is not put on their path.
* hypothesis draws the same examples on every run (a failure in CI can be rerun as it was);
  ``--hypothesis-profile=explore`` draws new ones.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or os.curdir).resolve() != ROOT]
os.environ["PYTHONSAFEPATH"] = "1"

from hypothesis import settings  # noqa: E402

settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("repeatable")
