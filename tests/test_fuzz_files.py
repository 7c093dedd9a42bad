"""Whole problem files, fuzzed: random TOML documents built from the shipped files with valid and
invalid values in the study fields, unknown and missing keys, tables swapped for values and
corrupted bytes. ``trajopt run`` must accept each one (reach the solve) or refuse it with exit 2
and one line on stderr — never a traceback.

Most examples stop where the solve would start (``run_study`` is replaced by a marker), so the
whole file-to-problem path is fuzzed quickly; a few small formation files are solved for real.
"""

from __future__ import annotations

import copy
import math
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

import trajopt.app.cli
from trajopt.problems import problem_files
from trajopt.problems.spec import read_toml
from trajopt.app.cli import EXIT_INPUT, main
from trajopt.app.report.toml_text import dumps

FILES = problem_files()
#: one shipped file per study, cheap to build (the wake and level-set studies take ~0.5 s per build)
QUICK = ["rankine_circle_map", "adaptive_moderate", "prototype_slots", "rheotaxis", "splay_aerosonde",
         "wake_observability", "sensor_config_montecarlo", "station_holding_high_re"]
SLOW = ["refuelling_rhc", "levelset_cost_to_go"]


class Accepted(Exception):
    """The file was built into a problem and handed to the solver."""


def _leaves(table: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for k, v in table.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out += _leaves(v, (*prefix, k))
    return out


#: unknown keys: printable text (a key holding a control character is the known bug below)
KEYS = st.text(st.characters(blacklist_categories=("Cc", "Cs")), min_size=1, max_size=8)
scalars = st.one_of(
    st.integers(min_value=-10**20, max_value=10**20), st.integers(min_value=-3, max_value=300),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=-5, max_value=5),
    st.booleans(), st.text(max_size=12), st.sampled_from(["rankine", "grid", "ccw", "unobservability_index", ""]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(KEYS, inner, max_size=3)),
                      max_leaves=6)


def _get(table: dict, path: tuple):
    for part in path:
        table = table[part]
    return table


def _near(value):
    """Values of ``value``'s type close to it (a number scaled or shifted, a list with one entry changed)."""
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return (st.integers(min_value=value - 2, max_value=value + 2) | st.just(value * 2)
                | st.sampled_from([-1, 0, 10**12, 2**63 - 1, -(2**63)]))
    if isinstance(value, float):
        return (st.floats(min_value=0.5, max_value=2.0).map(lambda f: value * f) | st.just(-value) | st.just(0.0)
                | st.sampled_from([math.inf, -math.inf, math.nan, 1e308, 5e-324]))
    if isinstance(value, list) and value:
        return st.integers(0, len(value) - 1).flatmap(
            lambda i: _near(value[i]).map(lambda v: [*value[:i], v, *value[i + 1:]]))
    return st.just(value)


@st.composite
def documents(draw, names: list[str]) -> str:
    """A problem file: a shipped one with 1–3 random edits, then maybe corrupted bytes."""
    name = draw(st.sampled_from(names))
    table = copy.deepcopy(read_toml(FILES[name]))
    for _ in range(draw(st.integers(1, 3))):
        paths = _leaves(table)
        kind = draw(st.sampled_from(["near"] * 6 + ["special"] * 2 + ["set", "set", "drop", "unknown", "study"]))
        if not paths or kind == "study":
            table["study"] = draw(st.one_of(values, st.sampled_from(["formation_selection", "sensor_placement"])))
            continue
        if kind == "special":  # a number field set to an edge value (non-finite, huge, zero, negative)
            numeric = [q for q in paths if isinstance(_get(table, q), (int, float)) and not isinstance(_get(table, q), bool)]
            paths = numeric or paths
        path = draw(st.sampled_from(paths))
        node = table
        for part in path[:-1]:
            node = node[part]
        if kind == "special":
            node[path[-1]] = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1, 0, 0.0, 2**63 - 1]))
        elif kind == "near":  # a value of the same type near the shipped one: mostly valid
            node[path[-1]] = draw(_near(node[path[-1]]))
        elif kind == "set":
            node[path[-1]] = draw(values)
        elif kind == "drop":
            del node[path[-1]]
        else:
            node[draw(KEYS)] = draw(scalars)
    text = dumps(table)
    if draw(st.integers(0, 9)) == 0:  # a tenth of the files: bytes corrupted at a random place
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.sampled_from(["\x00", "[[", "= =", "\"", "\n[flow]\n", "\udcff"])) + text[at:]
    return text


def _event(name: str) -> None:
    """Count an outcome in hypothesis's statistics (outside a hypothesis test: nothing)."""
    try:
        event(name)
    except InvalidArgument:
        pass


def _check(text: str, tmp_path: Path, capsys, monkeypatch, solve: bool = False) -> int:
    here = Path(tempfile.mkdtemp(dir=tmp_path))  # hypothesis reuses tmp_path across examples
    f = here / "fuzz.toml"
    f.write_bytes(text.encode("utf-8", errors="surrogateescape"))
    out = here / "out"
    if not solve:
        def accepted(problem, *args, **kwargs):
            raise Accepted

        monkeypatch.setattr(trajopt.app.cli, "run_study", accepted)
    try:
        code = main(["run", str(f), "--out", str(out), "--quiet"])
    except Accepted:
        capsys.readouterr()
        _event("accepted")
        return -1
    _event(f"exit {code}")
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    if code == EXIT_INPUT:
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("trajopt: error: "), captured.err
        assert not out.exists(), "a refused file must not leave a report"
    else:
        assert solve and code in (0, 1, 3), (code, captured.err)
    return code


_FAST = settings(max_examples=70, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                          HealthCheck.too_slow])


@_FAST
@given(text=documents(QUICK))
def test_fuzzed_files_are_accepted_or_refused_in_one_line(text, tmp_path, capsys, monkeypatch):
    with monkeypatch.context() as m:
        _check(text, tmp_path, capsys, m)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=documents(SLOW))
def test_fuzzed_guidance_files_are_accepted_or_refused_in_one_line(text, tmp_path, capsys, monkeypatch):
    with monkeypatch.context() as m:
        _check(text, tmp_path, capsys, m)


@st.composite
def small_formation_files(draw) -> str:
    """A Fig 5.4 file with a 1–3 candidate grid and short horizon, then random (valid or not) values."""
    table = read_toml(FILES["rankine_circle_center"])
    start = draw(st.sampled_from([0.0, 20.0, 28.0, 45.0, -5.0]))
    table["decision"]["center_distance"] = {"start": start, "stop": start + draw(st.sampled_from([0.0, 4.0, -1.0])),
                                            "num": draw(st.sampled_from([1, 2, 0]))}
    table["observability"]["horizon"] = draw(st.sampled_from([20.0, 40.0, 0.0, float("inf")]))
    table["decision"]["radius"] = draw(st.sampled_from([10.0, 5.0, 0.0, "ten"]))
    table["flow"]["v_max"] = draw(st.sampled_from([0.6, 1.2, -0.1]))
    table["simulation"]["dt"] = draw(st.sampled_from([0.1, 0.25, 1e-9, -0.1]))
    table["vehicles"]["n"] = draw(st.sampled_from([1, 2, 0]))
    return dumps(table)


@settings(max_examples=5, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(text=small_formation_files())
def test_small_fuzzed_formation_files_solve_or_are_refused(text, tmp_path, capsys):
    _check(text, tmp_path, capsys, None, solve=True)


def test_the_generator_writes_toml_the_reader_parses():
    for name in QUICK + SLOW:
        table = read_toml(FILES[name])
        assert tomllib.loads(dumps(table)) == table


@pytest.mark.parametrize("name", QUICK + SLOW)
def test_each_shipped_file_reaches_the_solve(name, tmp_path, capsys, monkeypatch):
    """The fuzz starts from files that are accepted as they are."""
    assert _check(dumps(read_toml(FILES[name])), tmp_path, capsys, monkeypatch) == -1


def test_an_unknown_key_with_a_control_character_is_still_one_line(tmp_path, capsys, monkeypatch):
    text = dumps(read_toml(FILES["rankine_circle_map"])).replace("[flow]", '"\\r" = 0\n\n[flow]', 1)
    assert tomllib.loads(text)["\r"] == 0
    assert _check(text, tmp_path, capsys, monkeypatch) == EXIT_INPUT
