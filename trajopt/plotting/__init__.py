"""Figure helpers that several studies' figures share (matplotlib, imported when drawn).

* :mod:`trajopt.plotting.figures` — common plots: maps, traces, histograms, comparison tables;
* :mod:`trajopt.plotting.follower` — the follower-guidance plots of Chapter 6.
"""
