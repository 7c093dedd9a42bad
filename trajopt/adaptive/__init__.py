"""Adaptive sampling (Chapter 5): a mission alternates estimating the flow with a grid Bayes
filter and choosing the formation that makes the estimate most observable.

* :mod:`trajopt.adaptive.mission` — the mission, its candidate formations and their scoring;
* :mod:`trajopt.adaptive.interval` — one measurement interval (fly, measure, filter, MAP) as one
  compiled loop.
"""
