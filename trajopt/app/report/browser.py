"""Load report pages in headless Chromium and report broken images, broken links and console errors.

A small client of the Chrome DevTools Protocol over ``--remote-debugging-pipe`` (JSON messages
ended by NUL on file descriptors 3 and 4), so it needs nothing beyond the standard library and a
``chromium`` executable. :func:`check_site` starts at one page, follows the ``.html`` pages it
links to inside the same folder, and for each page collects

* every ``<img>`` that did not load (``naturalWidth == 0``),
* every link or image whose address is not relative (a report must be self-contained),
* every relative link whose target file does not exist,
* every console error, uncaught exception and failed resource load.

Run as ``python -m trajopt.app.report.browser reports/x/index.html`` to print the problems found.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

__all__ = ["find_chromium", "Browser", "PageCheck", "check_site", "BrowserError", "raw_json_blocks", "JSON_PRE_LINES"]

#: executable names tried in order
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

_PAGE_FACTS = """JSON.stringify({
  images: Array.from(document.images).map(i => ({src: i.getAttribute('src'), loaded: i.complete && i.naturalWidth > 0})),
  links: Array.from(document.querySelectorAll('a[href]')).map(a => ({href: a.getAttribute('href'), url: a.href})),
  title: document.title,
  pre: Array.from(document.querySelectorAll('pre')).map(p => p.innerText)
})"""

#: a ``<pre>`` block of JSON longer than this many lines is a raw dump, not something to read
JSON_PRE_LINES = 10


def raw_json_blocks(blocks: list[str], limit: int = JSON_PRE_LINES) -> list[str]:
    """One line per ``<pre>`` block of ``blocks`` that holds JSON (starts with ``{`` or ``[``)
    over ``limit`` lines long."""
    out = []
    for text in blocks:
        lines = text.strip().splitlines()
        if lines and lines[0].lstrip()[:1] in ("{", "[") and len(lines) > limit:
            out.append(f"raw JSON on the page: a <pre> block of {len(lines)} lines (at most {limit})")
    return out


class BrowserError(RuntimeError):
    """Chromium could not be started or stopped answering."""


def find_chromium() -> str | None:
    """Path of a Chromium executable on PATH (``$CHROMIUM`` first), or None."""
    env = os.environ.get("CHROMIUM")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass
class PageCheck:
    """What loading one page found.

    Attributes
    ----------
    path : Path
    title : str
    images : int
        Images on the page.
    links : list of str
        Relative links (``href`` as written).
    problems : list of str
        One line each; empty when the page is clean.
    """

    path: Path
    title: str = ""
    images: int = 0
    links: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


class Browser:
    """A headless Chromium driven over the DevTools pipe; use as a context manager."""

    def __init__(self, executable: str | None = None, timeout: float = 30.0) -> None:
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise BrowserError("no chromium executable on PATH")
        self.timeout = timeout
        self._next = 0
        self._events: list[dict[str, Any]] = []
        self._buffer = b""

    def __enter__(self) -> "Browser":
        self._profile = tempfile.mkdtemp(prefix="trajopt-chromium-")
        to_child_r, self._to_child = _high(os.pipe())
        self._from_child, from_child_w = _high(os.pipe())

        def wire() -> None:  # in the child: its fd 3 reads our commands, its fd 4 carries the replies
            os.dup2(to_child_r, 3)
            os.dup2(from_child_w, 4)

        args = [self.executable, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions", "--mute-audio",
                "--allow-file-access-from-files", "--remote-debugging-pipe", f"--user-data-dir={self._profile}",
                "about:blank"]
        self._proc = subprocess.Popen(args, preexec_fn=wire, pass_fds=(3, 4),
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        try:
            target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
            self._session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Page", "Runtime", "Log", "Network"):
                self.call(f"{domain}.enable", session=True)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self._proc.poll() is None:
                try:
                    self._send("Browser.close", {}, None)
                    self._proc.wait(timeout=5)
                except (OSError, subprocess.TimeoutExpired):
                    self._proc.kill()
                    self._proc.wait(timeout=5)
        finally:
            for fd in (self._to_child, self._from_child):
                try:
                    os.close(fd)
                except OSError:
                    pass
            shutil.rmtree(self._profile, ignore_errors=True)

    def _send(self, method: str, params: dict, session: str | None) -> int:
        self._next += 1
        msg: dict[str, Any] = {"id": self._next, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        return self._next

    def _read(self, deadline: float) -> dict[str, Any]:
        import select

        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError("chromium did not answer in time")
            ready, _, _ = select.select([self._from_child], [], [], left)
            if ready:
                chunk = os.read(self._from_child, 1 << 20)
                if not chunk:
                    raise BrowserError("chromium closed the DevTools pipe")
                self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def call(self, method: str, params: dict | None = None, *, session: bool = False) -> dict[str, Any]:
        """Send one command and return its result; events that arrive meanwhile are kept."""
        ident = self._send(method, params or {}, self._session if session else None)
        deadline = time.monotonic() + self.timeout
        while True:
            msg = self._read(deadline)
            if msg.get("id") == ident:
                if "error" in msg:
                    raise BrowserError(f"{method}: {msg['error'].get('message')}")
                return msg.get("result", {})
            if "method" in msg:
                self._events.append(msg)

    def wait_for(self, method: str) -> dict[str, Any]:
        """Wait for an event (kept events first)."""
        deadline = time.monotonic() + self.timeout
        while True:
            for i, ev in enumerate(self._events):
                if ev["method"] == method:
                    return self._events.pop(i)
            msg = self._read(deadline)
            if "method" in msg:
                self._events.append(msg)

    def load(self, path: Path) -> tuple[dict[str, Any], list[str]]:
        """Load a local page; returns the page's facts (images, links, title) and its console errors."""
        self._events.clear()
        self.call("Page.navigate", {"url": path.resolve().as_uri()}, session=True)
        self.wait_for("Page.loadEventFired")
        facts = json.loads(self.call("Runtime.evaluate", {"expression": _PAGE_FACTS, "returnByValue": True},
                                     session=True)["result"]["value"])
        time.sleep(0.2)  # let late console messages arrive
        self.call("Runtime.evaluate", {"expression": "0"}, session=True)
        return facts, _errors(self._events)


def _high(fds: tuple[int, int]) -> tuple[int, int]:
    """The pipe's descriptors moved to numbers above 4, so wiring the child's 3 and 4 clobbers neither."""
    import fcntl

    out = tuple(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in fds)
    for fd in fds:
        os.close(fd)
    return out  # type: ignore[return-value]


def _errors(events: list[dict[str, Any]]) -> list[str]:
    """Console errors, uncaught exceptions and failed loads among DevTools events."""
    out = []
    for ev in events:
        m, p = ev["method"], ev.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console error: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif m == "Runtime.exceptionThrown":
            out.append("uncaught exception: " + str(p.get("exceptionDetails", {}).get("text", "")))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            out.append(f"console error: {e.get('text', '')} {e.get('url', '')}".strip())
        elif m == "Network.loadingFailed" and not p.get("canceled"):
            out.append(f"failed to load a resource: {p.get('errorText', '')}")
    return out


def _relative_target(page: Path, ref: str) -> Path | None:
    """The file a relative reference points to, or None when it is not relative."""
    parts = urlsplit(ref)
    if parts.scheme or parts.netloc or ref.startswith("/"):
        return None
    if not parts.path:
        return page
    return (page.parent / unquote(parts.path)).resolve()


def check_site(start: str | Path, *, browser: Browser | None = None, follow: bool = True) -> list[PageCheck]:
    """Load ``start`` and (with ``follow``) every ``.html`` page it links to under its folder.

    Returns
    -------
    list of PageCheck
        One per page loaded, in the order visited.
    """
    start = Path(start).resolve()
    root = start.parent
    own = browser is None
    b = Browser() if own else browser
    if own:
        b.__enter__()
    try:
        queue, seen, checks = [start], {start}, []
        while queue:
            page = queue.pop(0)
            facts, errors = b.load(page)
            check = PageCheck(page, facts.get("title", ""), len(facts["images"]))
            check.problems.extend(errors)
            check.problems.extend(raw_json_blocks(facts.get("pre", [])))
            for img in facts["images"]:
                src = img["src"] or ""
                if _relative_target(page, src) is None:
                    check.problems.append(f"image address is not relative: {src}")
                if not img["loaded"]:
                    check.problems.append(f"image did not load: {src}")
            for link in facts["links"]:
                href = link["href"]
                target = _relative_target(page, href)
                if target is None:
                    check.problems.append(f"link is not relative: {href}")
                    continue
                check.links.append(href)
                if not target.exists():
                    check.problems.append(f"link target missing: {href}")
                elif follow and target.suffix == ".html" and root in target.parents and target not in seen:
                    seen.add(target)
                    queue.append(target)
            checks.append(check)
        return checks
    finally:
        if own:
            b.__exit__(None, None, None)


def main(argv: list[str] | None = None) -> int:
    """Print every problem found on the pages under each given start page; exit 1 if any."""
    argv = sys.argv[1:] if argv is None else argv
    bad = 0
    for start in argv:
        for c in check_site(start):
            print(f"{c.path}: {c.images} images, {len(c.links)} links, {len(c.problems)} problems")
            for p in c.problems:
                print(f"  {p}")
            bad += len(c.problems)
    return 1 if bad else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
