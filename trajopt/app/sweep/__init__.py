"""Sweeps: a study solved and validated over a grid of field values (``trajopt sweep``).

:mod:`~trajopt.app.sweep.plan` (the grid and seeds), :mod:`~trajopt.app.sweep.run` (the
parallel run with checkpoints), :mod:`~trajopt.app.sweep.task` (one variant),
:mod:`~trajopt.app.sweep.store` (the checkpoints), :mod:`~trajopt.app.sweep.dataset` (the
``xarray.Dataset``) and :mod:`~trajopt.app.sweep.report` (the sweep's page).
"""
