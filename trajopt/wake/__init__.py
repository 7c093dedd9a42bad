"""The leader's wake seen by a follower wing (Chapter 6): the observability map of the wake
parameters over follower positions, the wake estimator and the leader tracking filter.

* :mod:`trajopt.wake.observability` — the ξ map over follower positions (a fast batched map);
* :mod:`trajopt.wake.estimation` — the grid filter over the leader's relative position;
* :mod:`trajopt.wake.tracking` — the tracking filter along a follower's path.

The wake flow and the lifting-line follower are models (:mod:`trajopt.flows.wake`,
:mod:`trajopt.flows.lifting_line`).
"""
