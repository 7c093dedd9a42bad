"""The README is an entry a user can follow: short, and every example in it works.

* It is at most 300 lines, and holds the set-up commands CI runs (``.ci/run``).
* Every ```python block runs. The blocks run in order, in one namespace and one temporary
  folder, as a reader who pastes them one after another would; a ```toml block whose first line
  is a comment naming a path (``# problems/mine.toml: ...``) is written there first. A block
  whose first line is ``# readme: not run`` is skipped (for a long solve; none is today).
* Every ``trajopt ...`` line of a ```bash/```sh block parses with the command's own argument
  parser, and names problem files, fields, run folders and benchmark entries that exist (the
  shell blocks of ``docs/`` are held to parsing).
* Every relative link of the README and of ``docs/`` resolves, anchors included.
* The studies table lists every study of the registry with its shipped files.
* Every module, object and file the README and ``docs/`` name (``trajopt.x.y``,
  ``trajopt/x/y.py``, ``problems/...``, ``tests/...``) exists, so a rename that forgets
  the docs fails here.
"""

from __future__ import annotations

import importlib
import re
import shlex
import time
import unicodedata
from pathlib import Path

import pytest

from trajopt.app.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SKIP = "# readme: not run"

FENCE = re.compile(r"^```(\w*)\s*$")


def blocks(path: Path = README) -> list[tuple[str, str, int]]:
    """Fenced blocks of a markdown file as (language, text, first line number)."""
    out, lang, start, body = [], None, 0, []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        fence = FENCE.match(line.strip())
        if lang is None and fence:
            lang, start, body = fence.group(1), number + 1, []
        elif lang is not None and line.strip() == "```":
            out.append((lang, "\n".join(body) + "\n", start))
            lang = None
        elif lang is not None:
            body.append(line)
    assert lang is None, f"{path.name}: a fenced block opened at line {start - 1} is not closed"
    return out


def toml_files() -> dict[str, str]:
    """The problem files the README writes: ```toml blocks whose first line names a path."""
    files = {}
    for lang, text, _ in blocks():
        first = text.splitlines()[0] if text.strip() else ""
        m = re.match(r"#\s*([\w./-]+\.toml)\b", first)
        if lang == "toml" and m:
            files[m.group(1)] = text
    return files


def shell_commands(path: Path = README) -> list[tuple[list[str], int]]:
    """Every ``trajopt ...`` command of a page's shell blocks, split as a shell would."""
    commands = []
    for lang, text, start in blocks(path):
        if lang not in ("bash", "sh", "shell", "console"):
            continue
        joined = text.replace("\\\n", " ")
        for offset, line in enumerate(joined.splitlines()):
            if lang == "console":  # a prompt line is a command, the rest is its output
                if not line.lstrip().startswith("$ "):
                    continue
                line = line.lstrip()[2:]
            for part in re.split(r"\s*(?:&&|;|\|\|)\s*", line):
                argv = shlex.split(part, comments=True)
                if argv and argv[0] == "trajopt":
                    commands.append((argv, start + offset))
    return commands


def test_the_readme_is_an_entry_of_at_most_300_lines():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines; move the detail to docs/"


def test_the_readme_states_the_set_up_commands_ci_runs():
    shell = [text for lang, text, _ in blocks() if lang in ("bash", "sh")]
    lines = {line.strip() for text in shell for line in text.splitlines()}
    install, test = 'python3 -m pip install ".[test]"', "python3 -m pytest"
    assert install in lines and test in lines
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert f"{install} && {test}" in ci


def test_the_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name, text in toml_files().items():
        target = tmp_path / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    namespace: dict = {"__name__": "__readme__"}
    ran, seconds = 0, {}
    for lang, text, start in blocks():
        if lang != "python" or text.lstrip().startswith(SKIP):
            continue
        began = time.perf_counter()
        try:
            exec(compile(text, f"README.md:{start}", "exec", dont_inherit=True), namespace)  # as pasted: no future imports of this file
        except Exception as exc:  # the block's line numbers are in the traceback
            raise AssertionError(f"the python block at README.md line {start} failed: {exc!r}") from exc
        seconds[start] = time.perf_counter() - began
        ran += 1
    assert ran >= 2, "the README's Python examples are gone"
    print("python blocks, seconds by first line:", {k: round(v, 2) for k, v in seconds.items()})


def _shipped_or_written(name: str, written: dict[str, str]) -> Path | None:
    """The problem file a ``trajopt run`` argument names, in the checkout or written by the README."""
    from trajopt.problems import problem_files

    if name in written:
        return Path(name)
    if (ROOT / name).is_file():
        return ROOT / name
    stems = {Path(n).stem: Path(n) for n in written if Path(n).parent == Path("problems")}
    if name in stems:
        return stems[name]
    return problem_files(ROOT).get(name)


@pytest.mark.parametrize("argv, line", shell_commands(), ids=lambda v: " ".join(v) if isinstance(v, list) else str(v))
def test_a_shell_command_parses_and_names_what_exists(argv, line, tmp_path, monkeypatch):
    from trajopt.app import bench
    from trajopt.problems import load_problem

    try:
        args = build_parser().parse_args(argv[1:])
    except SystemExit as exc:
        pytest.fail(f"README.md line {line}: `{' '.join(argv)}` does not parse (exit {exc.code})")
    written = toml_files()
    monkeypatch.chdir(tmp_path)
    for name, text in written.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    if args.command in ("run", "sweep"):
        path = _shipped_or_written(args.file, written)
        assert path is not None, f"README.md line {line}: no problem file or name {args.file!r}"
        overrides = list(getattr(args, "set", None) or [])
        for spec in getattr(args, "grid", None) or []:
            field, _, values = spec.partition("=")
            first = re.split(r"[:,]", values)[0]
            overrides.append(f"{field}={first}")
        load_problem(path if path.is_absolute() else tmp_path / path, overrides)  # fields exist, values accepted
    elif args.command == "report" and args.dirs:
        made = set()
        for earlier, _ in shell_commands():
            if earlier[:2] == ["trajopt", "run"]:
                ran = build_parser().parse_args(earlier[1:])
                made.add(ran.out or f"reports/{Path(ran.file).stem}")
        missing = [d for d in args.dirs if d.rstrip("/") not in made]
        assert not missing, f"README.md line {line}: {missing} are not written by a `trajopt run` of the README"
    elif args.command == "bench":
        unknown = [n for n in args.names if n not in bench.available()]
        assert not unknown, f"README.md line {line}: no benchmark entries {unknown}"


def test_the_shell_commands_of_the_docs_parse():
    bad = []
    for page in _markdown_files()[1:]:
        for argv, line in shell_commands(page):
            try:
                build_parser().parse_args(argv[1:])
            except SystemExit:
                bad.append(f"{page.relative_to(ROOT)}:{line}: {' '.join(argv)}")
    assert not bad, "commands that do not parse: " + "; ".join(bad)


def _slug(heading: str) -> str:
    """The anchor a markdown renderer (GitHub's) gives a heading."""
    text = unicodedata.normalize("NFC", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, flags=re.M)}


def _markdown_files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


@pytest.mark.parametrize("page", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    text = page.read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue
        file, _, anchor = target.partition("#")
        dest = (page.parent / file).resolve() if file else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: links that do not resolve: {broken}"


def test_the_readme_links_every_docs_page():
    text = README.read_text(encoding="utf-8")
    pages = [p for p in sorted((ROOT / "docs").glob("*.md"))]
    missing = [p.name for p in pages if f"docs/{p.name}" not in text]
    assert not missing, f"README.md does not link {missing}"


def test_the_studies_table_lists_every_study_and_its_files():
    import trajopt

    rows = {}
    for line in README.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\|\s*\[`(\w+)`\]\((docs/studies/\w+\.md)\)\s*\|.*\|\s*([^|]*)\|\s*$", line)
        if m:
            rows[m.group(1)] = (m.group(2), set(re.findall(r"`(\w+)`", m.group(3))))
    for study in trajopt.studies():
        assert study.name in rows, f"the README's studies table has no row for {study.name}"
        page, files = rows[study.name]
        assert page == f"docs/studies/{study.name}.md" and (ROOT / page).is_file()
        assert files == set(study.files), f"{study.name}: the table lists {sorted(files)}, shipped {sorted(study.files)}"


def _named_in_docs() -> tuple[set[str], set[str]]:
    """Dotted ``trajopt.`` names and repository paths quoted in the README and docs/."""
    names, paths = set(), set()
    for page in _markdown_files():
        if page.name == "problem-files.md":  # generated from the code (tests/test_report_docs.py)
            continue
        text = page.read_text(encoding="utf-8")
        names |= set(re.findall(r"`(trajopt(?:\.[A-Za-z_]\w*)+)", text))
        paths |= set(re.findall(r"`((?:trajopt|problems|solvers|tests)/[\w/.-]*\w/?)", text))
    return names, paths


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def test_every_module_and_file_the_docs_name_exists():
    names, paths = _named_in_docs()
    bad = []
    for name in sorted(names):
        try:
            _resolve(name)
        except (ImportError, AttributeError) as exc:
            bad.append(f"{name} ({exc})")
    written = set(toml_files())
    bad += [p for p in sorted(paths) if p not in written and not (ROOT / p.rstrip("/")).exists()]
    assert not bad, f"the README or docs/ name what does not exist: {bad}"
