"""Test-suite settings: hypothesis draws the same examples on every run (a failure in CI can
be rerun as it was); ``--hypothesis-profile=explore`` draws new ones."""

from hypothesis import settings

settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("repeatable")
