"""Progress: bars with ETA on a terminal (MILP rounds, IPOPT solves, a mission's optimisations),
nothing on stderr off a terminal or under ``--quiet``, and ``--quiet`` holding for its own run only."""

from __future__ import annotations

import io
import sys
import time

from trajopt import progress
from trajopt.app.cli import EXIT_OK, main


class Terminal:
    """A stderr stand-in that says it is a terminal and keeps what is written."""

    def __init__(self) -> None:
        self.text = ""

    def isatty(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass


def _on_terminal(monkeypatch) -> Terminal:
    """Make stderr a terminal for the rest of the test (set in the test body: pytest's capture
    puts its own stderr back between fixture setup and the test)."""
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    return term


def test_a_bar_has_a_count_and_an_eta_on_a_terminal(monkeypatch):
    terminal = _on_terminal(monkeypatch)
    with progress.bar(4, "rounds", unit="round", mininterval=0) as bar:
        for _ in range(4):
            time.sleep(0.01)
            bar.update(1)
    assert "rounds" in terminal.text and "/4 [" in terminal.text and "<00:" in terminal.text


def test_no_bar_when_quiet_or_off_a_terminal(capsys, monkeypatch):
    terminal = _on_terminal(monkeypatch)
    progress.set_enabled(False)
    try:
        with progress.bar(3, "rounds") as bar:
            bar.update(3)
        with progress.heartbeat("mission", every=0.01):
            time.sleep(0.05)
    finally:
        progress.set_enabled(True)
    assert terminal.text == ""
    assert not progress.shown(object())  # a stream with no isatty
    assert progress.shown(terminal)
    log = io.StringIO()  # a log file: no bar, even with progress on
    monkeypatch.setattr(sys, "stderr", log)
    with progress.bar(3, "rounds") as bar:
        bar.update(3)
    with progress.heartbeat("mission", every=0.01):
        time.sleep(0.05)
    assert log.getvalue() == ""


def test_heartbeat_shows_elapsed_time(monkeypatch):
    terminal = _on_terminal(monkeypatch)
    with progress.heartbeat("mission of 9 optimisations", every=0.02):
        time.sleep(0.1)
    assert "mission of 9 optimisations: 00:00 elapsed" in terminal.text


def test_milp_rounds_are_counted_on_a_terminal(monkeypatch):
    terminal = _on_terminal(monkeypatch)
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    result = solve(load_problem("prototype_slots", ['objective.metric="sigma_min"']), "milp")  # several rounds
    assert result.success and result.stats["rounds"] > 1
    assert "MILP rounds" in terminal.text and f"{result.stats['rounds']}/200" in terminal.text


def test_ipopt_solves_are_counted_on_a_terminal(monkeypatch):
    terminal = _on_terminal(monkeypatch)
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    problem = load_problem("rankine_circle_center", ["decision.center_distance={start=20.0, stop=40.0, num=5}",
                                                     "observability.horizon=40.0"])
    result = solve(problem, "ipopt", coarse=5, refine=0, starts=1)
    assert result.stats["method"] == "ipopt"
    assert "IPOPT solves" in terminal.text and "/1 [" in terminal.text  # one start, no refinement


def test_run_off_a_terminal_writes_only_stage_lines(tmp_path, capsys):
    code = main(["run", "rankine_circle_center", "--no-validate", "--out", str(tmp_path / "r"),
                 "--set", "decision.center_distance={start=25.0, stop=30.0, num=2}"])
    captured = capsys.readouterr()
    assert code == EXIT_OK and captured.err == ""
    assert [ln for ln in captured.out.splitlines() if ln.startswith("trajopt: ")] == [
        ln for ln in captured.out.splitlines() if ln.startswith("trajopt: ")][:2]
    assert any(ln.startswith("trajopt: solving") for ln in captured.out.splitlines())


def test_quiet_holds_for_its_own_command_only(tmp_path, capsys):
    from trajopt.parallel import _PROGRESS

    assert main(["report", "--quiet", "no/such/dir"]) != EXIT_OK
    assert progress.enabled() and _PROGRESS["enabled"]


def test_receding_horizon_cycles_are_counted_on_a_terminal(monkeypatch):
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    terminal = _on_terminal(monkeypatch)
    result = solve(load_problem("formation_flight_rhc", ["guidance.t_final=3.0"]), "ipopt")
    assert result.extra["ipopt_solves"] == 3
    assert "planning cycles" in terminal.text and "/3 [" in terminal.text and "<00:" in terminal.text


def test_level_set_closed_loop_counts_simulated_time(monkeypatch):
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    terminal = _on_terminal(monkeypatch)
    result = solve(load_problem("refuelling_levelset", ["guidance.t_final=3.0"]), "levelset")
    assert result.success
    assert "simulated time: " in terminal.text and "/3.0 s [" in terminal.text


def test_a_scenario_shows_its_elapsed_time(monkeypatch):
    from trajopt.solvers.protocols import ScenarioOutcome
    from trajopt.solvers.scenario import solve_scenario

    class Slow:
        def simulate(self):
            time.sleep(0.05)
            return ScenarioOutcome(x={}, objective=0.0, message="flown")

    terminal = _on_terminal(monkeypatch)
    assert solve_scenario(Slow()).success
    assert "closed-loop scenario: 00:00 elapsed" in terminal.text


def test_a_single_mission_counts_its_optimisations_on_a_terminal(monkeypatch):
    """A mission draws a bar of Table 1's cycles (total 3 for a 450-unit mission)."""
    terminal = _on_terminal(monkeypatch)
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    result = solve(load_problem("adaptive_moderate", ["algorithm.duration=450.0"]))
    assert result.stats["iterations"] == 3
    # tqdm skips redraws closer than its refresh interval, so which counts are drawn depends on
    # timing; the counts themselves are checked through the hook in the next test
    assert "optimisations" in terminal.text and "/3 [" in terminal.text


def test_the_iteration_hook_sees_every_cycle_and_changes_nothing():
    from trajopt.problems import load_problem
    from trajopt.adaptive.mission import run_mission

    mission = load_problem("adaptive_moderate", ["algorithm.duration=450.0"]).mission()
    seen: list[int] = []
    hooked = run_mission(mission, 3, on_iteration=seen.append)
    plain = run_mission(mission, 3)
    assert seen == [1, 2, 3]
    assert (hooked.chi == plain.chi).all() and (hooked.estimates == plain.estimates).all()


def test_log_lines_off_a_terminal_every_tenth_and_every_30_seconds():
    """Off a terminal a long run prints a line at each 10 % and at least every 30 s, with the
    elapsed time and what is left; nothing in its first 10 s."""
    import io

    from trajopt.progress import LogLines

    now = [0.0]
    out = io.StringIO()
    lines = LogLines(400, "missions", clock=lambda: now[0], stream=out)
    for _ in range(40):  # 10 % in the first 5 s: too early for a line
        now[0] += 0.125
        lines.update()
    assert out.getvalue() == ""
    now[0] = 12.0
    lines.update()  # 41 of 400 after 12 s
    for _ in range(39):
        now[0] += 0.3
        lines.update()  # reaches 80 (20 %)
    now[0] += 31.0
    lines.update()  # no new tenth, but 31 s since the last line
    got = out.getvalue().splitlines()
    assert got[0] == "trajopt: missions 41/400 (10 %), 12 s elapsed, about 1 min 45 s left"
    assert got[1].startswith("trajopt: missions 80/400 (20 %), 24 s elapsed, about 1 min 35 s left")
    assert got[2].startswith("trajopt: missions 81/400 (20 %), 55 s elapsed")
    assert len(got) == 3


def test_the_command_line_turns_log_lines_on_for_its_run_only(tmp_path, capsys):
    from trajopt import progress
    from trajopt.app.cli import main

    assert not progress.log_lines()
    assert main(["run", "rankine_circle_center", "--no-validate", "--out", str(tmp_path / "r"),
                 "--set", "decision.center_distance={start=20.0, stop=30.0, num=3}"]) == 0
    assert not progress.log_lines()  # a library caller's scripts stay quiet afterwards
