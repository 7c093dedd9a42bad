"""Generated pages load in headless Chromium with every image and link resolving and a clean console.

Needs Debian's ``chromium``: ``.ci/run`` installs it when absent (and fails if it cannot), so CI
always runs these; elsewhere, without it, the module is skipped with the reason.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from trajopt.app.cli import EXIT_OK, main
from trajopt.app.report.browser import Browser, check_site, find_chromium

ROOT = Path(__file__).resolve().parents[1]

if find_chromium() is None:
    pytest.skip("chromium is not installed (apt-get install -y chromium; .ci/run installs it)", allow_module_level=True)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """Two runs combined into one index, and a reproductions index of a small Fig 5.4 file."""
    base = tmp_path_factory.mktemp("site")
    small = "decision.center_distance={start=25.0, stop=30.0, num=2}"
    assert main(["run", "rankine_circle_center", "--quiet", "--out", str(base / "a"), "--set", small]) == EXIT_OK
    assert main(["run", "rankine_circle_center", "--quiet", "--no-validate", "--out", str(base / "b"),
                 "--set", small, "--set", "flow.r_max=31"]) == EXIT_OK
    assert main(["report", str(base / "a"), str(base / "b"), "--out", str(base / "combined")]) == EXIT_OK
    problems = base / "problems"
    problems.mkdir()
    text = (ROOT / "problems" / "rankine_circle_center.toml").read_text()
    (problems / "fig54_small.toml").write_text(
        re.sub(r"center_distance = \{[^}]*\}", "center_distance = { start = 25.0, stop = 30.0, num = 2 }", text))
    assert main(["report", "--reproductions", "--quiet", "--problems", str(problems), "--out", str(base / "repro")]) == EXIT_OK
    assert main(["run", "wake_observability", "--quiet", "--out", str(base / "wake"), "--set",
                 "decision.y_L={start=-2.0, stop=2.0, num=7}", "--set", "decision.z_L={start=-2.0, stop=2.0, num=7}"]) == EXIT_OK
    return base


@pytest.fixture(scope="module")
def browser():
    with Browser() as b:
        yield b


@pytest.mark.parametrize("start, pages", [("combined/index.html", 3), ("repro/index.html", 2), ("a/index.html", 1),
                                         ("wake/index.html", 1)])
def test_pages_load_cleanly(site, browser, start, pages):
    checks = check_site(site / start, browser=browser)
    assert len(checks) == pages, [c.path for c in checks]
    for c in checks:
        assert c.problems == [], f"{c.path}: {c.problems}"
        assert c.title
    runs = [c for c in checks if c.path.parent != (site / start).parent or pages == 1]
    assert all(c.images >= 1 for c in runs), [(c.path, c.images) for c in runs]
    assert all(len(c.links) >= 3 for c in runs)


def test_the_checker_sees_a_broken_image_a_dead_link_an_absolute_link_and_a_console_error(site, browser, tmp_path):
    import shutil

    page_dir = tmp_path / "broken"
    shutil.copytree(site / "a", page_dir)
    png = next(page_dir.glob("*.png"))
    png.unlink()
    (page_dir / "run.json").unlink()
    html = (page_dir / "index.html").read_text()
    html = html.replace("</body>", "<a href='https://example.org/x'>x</a><script>console.error('boom')</script></body>")
    (page_dir / "index.html").write_text(html)
    (c,) = check_site(page_dir / "index.html", browser=browser)
    text = "\n".join(c.problems)
    assert f"image did not load: {png.name}" in text
    assert "link target missing: run.json" in text
    assert "link is not relative: https://example.org/x" in text
    assert "console error: boom" in text


def test_no_page_shows_a_raw_json_dump_and_the_checker_sees_one(site, browser, tmp_path):
    """Records are tables on the page (the full record is details.json); a long JSON <pre> is a problem."""
    import json
    import shutil

    for start in ("a/index.html", "wake/index.html", "combined/index.html"):
        html = (site / start).read_text()
        assert "<pre>{" not in html and "<pre>[" not in html, start
    assert (site / "wake" / "details.json").is_file() and "href='details.json'" in (site / "wake" / "index.html").read_text()
    page_dir = tmp_path / "dump"
    shutil.copytree(site / "a", page_dir)
    dump = json.dumps(json.loads((page_dir / "result.json").read_text()), indent=2)
    html = (page_dir / "index.html").read_text().replace("</body>", f"<pre>{dump}</pre></body>")
    (page_dir / "index.html").write_text(html)
    (c,) = check_site(page_dir / "index.html", browser=browser)
    assert any(p.startswith("raw JSON on the page") for p in c.problems), c.problems
