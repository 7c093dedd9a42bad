"""The application on top of the library: what ``trajopt`` the command and the public API do.

* :mod:`trajopt.app.run` — solve and validate (:func:`trajopt.run`);
* :mod:`trajopt.app.cli` — the ``trajopt`` command;
* :mod:`trajopt.app.sweep` — sweeps over field values: plan, run, task, store, dataset, report;
* :mod:`trajopt.app.report` — report pages, combined indexes, the reproductions pass;
* :mod:`trajopt.app.bench` — the benchmark entries behind ``trajopt bench``.

Nothing below this package imports it.
"""
