"""Every figure a study draws is readable: labelled axes, labelled colour bars, legends without
empty entries, and a legend wherever several curves share an axes.

``matplotlib.figure.Figure.savefig`` is wrapped while shipped problem files run (made small with
``--set``), so each figure is inspected as it is saved, whichever study code drew it. The fast
variants run by default; every shipped file as written runs with ``-m slow``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from trajopt.app.cli import EXIT_OK, EXIT_VALIDATION, main  # noqa: E402
from trajopt.problems import problem_files  # noqa: E402

#: small variants of shipped files, one per figure path of each study (each a few seconds)
FAST = {
    "rankine_circle_center": ["decision.center_distance={start=20.0, stop=40.0, num=5}"],  # a 1-D map
    "rankine_circle_map": ["decision.center_distance={start=0.0, stop=60.0, num=4}",
                           "decision.radius={start=5.0, stop=25.0, num=3}"],
    "wake_observability": ["decision.y_L={start=-2.0, stop=2.0, num=7}", "decision.z_L={start=-2.0, stop=2.0, num=7}"],
    "levelset_cost_to_go": [],
    "rheotaxis": ["seeds.n=1", "loop.duration=12.0", "validation.transient=4.0",
                  "filter.U={start=0.01, stop=0.6, num=15}", "filter.alpha_deg={start=-15.0, stop=15.0, num=15}"],
    "adaptive_strong": [],
}


def lint(fig: Figure) -> list[str]:
    """What makes ``fig`` hard to read, one line per fault (empty when it is fine).

    Each visible axes that draws data has an x and a y label (3-D axes a z label too; an axes
    sharing an axis with one that is labelled counts as labelled); a legend has no empty entry;
    an axes with more than one curve has a legend; every colour bar names its quantity.
    """
    faults = []
    bars = {a for a in fig.axes if a.get_label() == "<colorbar>" or getattr(a, "_colorbar", None) is not None}

    def labelled(ax, which: str) -> bool:
        get = getattr(ax, f"get_{which}label")
        if get().strip():
            return True
        shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes() if which == "y" else None
        return shared is not None and any(getattr(o, f"get_{which}label")().strip() for o in shared.get_siblings(ax))

    for i, ax in enumerate(fig.axes):
        name = f"axes {i} ({ax.get_title() or 'untitled'})"
        if not ax.get_visible() or not ax.axison:
            continue
        if ax in bars:
            if not (ax.get_ylabel().strip() or ax.get_xlabel().strip()):
                faults.append(f"{name}: colour bar without a label")
            continue
        if not (ax.lines or ax.collections or ax.images or ax.patches):
            continue
        for which in ("x", "y", "z") if hasattr(ax, "get_zlabel") else ("x", "y"):
            if not labelled(ax, which):
                faults.append(f"{name}: no {which} label")
        legend = ax.get_legend()
        if legend is not None and any(not t.get_text().strip() for t in legend.get_texts()):
            faults.append(f"{name}: a legend entry without text")
        curves = [line for line in ax.lines if len(line.get_xdata()) > 2]
        if len(curves) > 1 and legend is None and not fig.legends:
            faults.append(f"{name}: {len(curves)} curves and no legend")
    return faults


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved while the test runs: ``[(file name, faults), ...]``."""
    seen: list[tuple[str, list[str]]] = []
    original = Figure.savefig

    def inspect(self, fname, *args, **kwargs):
        seen.append((Path(str(fname)).name, lint(self)))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", inspect)
    return seen


def _run(name: str, overrides: list[str], out: Path) -> None:
    args = ["run", name, "--quiet", "--out", str(out)]
    for o in overrides:
        args += ["--set", o]
    assert main(args) in (EXIT_OK, EXIT_VALIDATION)  # a failed verdict is still drawn


def _faults(seen) -> list[str]:
    return [f"{file}: {fault}" for file, faults in seen for fault in faults]


@pytest.mark.parametrize("name", list(FAST))
def test_a_small_run_draws_only_readable_figures(name, saved, tmp_path):
    _run(name, FAST[name], tmp_path / name)
    assert saved, f"{name} drew no figure"
    assert _faults(saved) == []


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(Path(p) for p in problem_files().values()), ids=lambda p: p.stem)
def test_every_shipped_file_draws_only_readable_figures(path, saved, tmp_path):
    _run(str(path), [], tmp_path / path.stem)
    assert _faults(saved) == []


def test_the_lint_sees_a_missing_label_an_unlabelled_colour_bar_and_curves_without_a_legend():
    fig, (a, b) = plt.subplots(1, 2)
    a.plot([0, 1, 2], [0, 1, 4])
    a.plot([0, 1, 2], [1, 2, 3])
    a.set_xlabel("t (s)")
    fig.colorbar(b.pcolormesh([[0, 1], [2, 3]]), ax=b)
    b.set_xlabel("x (m)")
    b.set_ylabel("y (m)")
    faults = lint(fig)
    plt.close(fig)
    assert any("no y label" in f for f in faults)
    assert any("2 curves and no legend" in f for f in faults)
    assert any("colour bar without a label" in f for f in faults)
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0, 1, 4], label="a")
    ax.plot([0, 1, 2], [1, 2, 3], label="b")
    ax.set(xlabel="t (s)", ylabel="y (m)")
    ax.legend()
    assert lint(fig) == []
    plt.close(fig)
