"""The benchmark table of docs/benchmarks.md, generated from one saved ``trajopt bench --json`` document.

``trajopt bench --table FILE`` prints it: one row per entry with its time, CPU time, baseline
(what it is and its time, measured in the same run), ratio, peak RSS and the load average before
and after the entry, under a line naming the machine the run was made on. An entry's time is its
``seconds``, or the key :data:`trajopt.app.bench.compare.TIME_KEYS` names for it (``rhc_solve``:
the median warm solve). A top-level ``"_run"`` object in the document (a note on the run, such
as when it was made and under what load) is not an entry: its ``note`` is printed under the
machine line.
"""

from __future__ import annotations

from typing import Any

__all__ = ["markdown_table"]

_HEADER = ("| entry | seconds | CPU s | baseline (same run) | baseline seconds | ratio | peak RSS MB (process so far) | load before → after |\n"
           "|---|---|---|---|---|---|---|---|")


def _num(value: Any, digits: int = 3) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return ""
    if value != value:  # NaN
        return "nan"
    if abs(value) >= 100:
        return f"{value:,.0f}".replace(",", " ")
    return f"{value:.{digits}g}"


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ") if text is not None else ""


def markdown_table(doc: dict[str, dict]) -> str:
    """The markdown table of the entries in ``doc`` (as printed by ``trajopt bench --json``).

    Parameters
    ----------
    doc : dict of str to dict
        Entry name -> report; keys starting with ``_`` are notes on the run, not entries.

    Returns
    -------
    str
        The machine line, the run's note (if any) and the table.
    """
    from trajopt.app.bench.compare import entry_time

    note = doc.get("_run", {}).get("note") if isinstance(doc.get("_run"), dict) else None
    doc = {k: v for k, v in doc.items() if not k.startswith("_")}
    rows = [_HEADER]
    for name, e in doc.items():
        load = e.get("entry_load_average_1min") or [None, None]
        rss = max(e.get("peak_rss_mb") or 0.0, e.get("peak_rss_children_mb") or 0.0) or None
        rows.append("| " + " | ".join([
            f"`{name}`", _num(entry_time(name, e)[1]), _num(e.get("cpu_seconds")), _cell(e.get("baseline", "")),
            _num(e.get("baseline_seconds")), _num(e.get("ratio")), _num(rss), f"{_num(load[0])} → {_num(load[1])}",
        ]) + " |")
    machines = {str(e.get("machine")) for e in doc.values() if e.get("machine")}
    first = next((e["machine"] for e in doc.values() if e.get("machine")), None)
    line = ""
    if first:
        simd = ", ".join(k for k, v in first.get("simd", {}).items() if v) or "none of AVX2/AVX-512"
        line = (f"Machine: {first.get('cpu')} ({simd}), {first.get('cores')} cores, {first.get('numba_threads')} "
                f"numba threads ({first.get('numba_threading_layer')}), Python {first.get('python')}, numba "
                f"{first.get('numba')}" + ("" if len(machines) == 1 else "; entries ran on different machines") + ".\n\n")
    if note:
        line += f"{_cell(note)}\n\n"
    return line + "\n".join(rows) + "\n"
