"""``python -m trajopt``: the ``trajopt`` command."""

from trajopt.app.cli import main

raise SystemExit(main())
