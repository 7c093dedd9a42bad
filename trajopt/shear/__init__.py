"""Altitude-induced speed regulation in a shear flow (Chapter 4).

* :mod:`trajopt.shear.feasibility` — which shears a splay or parallel formation can regulate;
* :mod:`trajopt.shear.estimation` — estimating the shear profile from the fleet's measurements;
* :mod:`trajopt.shear.loop` — the closed loop with the estimator.
"""
