"""The batch summary table: one row per job (id, status, sweep point, headline metrics),
written as ``summary.csv`` and printed as aligned text.

>>> rows = [{"job": "a-1", "status": "ok", "x": 0.5}, {"job": "a-2", "status": "failed"}]
>>> print(format_table(rows))
job  status  x
a-1  ok      0.5
a-2  failed
>>> summary_csv(rows).decode().splitlines()[0]
'job,status,x'
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

__all__ = ["summary_row", "summary_csv", "format_table"]


def summary_row(result: dict[str, Any]) -> dict[str, Any]:
    """A job's row from its ``result.json`` document."""
    job = result.get("job", {})
    row: dict[str, Any] = {"job": job.get("id", "?"), "status": result.get("status", "?")}
    for k, v in (job.get("overrides") or {}).items():
        row[k] = v
    for k, v in (result.get("metrics") or {}).items():
        row[k] = v
    err = result.get("error")
    if err:
        row["error"] = f"{err.get('type')}: {err.get('message')}".splitlines()[0][:200]
    return row


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    if "error" in cols:
        cols.remove("error")
        cols.append("error")
    return cols


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + " ".join(_cell(x) for x in v) + "]"
    return str(v)


def summary_csv(rows: Sequence[dict[str, Any]]) -> bytes:
    """The rows as CSV (a header of every column seen)."""
    cols = _columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue().encode()


def format_table(rows: Sequence[dict[str, Any]], max_rows: int | None = None) -> str:
    """The rows as aligned text (the first ``max_rows`` and a count of the rest)."""
    cols = _columns(rows)
    shown = list(rows if max_rows is None else rows[:max_rows])
    cells = [[c for c in cols]] + [[_cell(r.get(c))[:60] for c in cols] for r in shown]
    widths = [max(len(row[j]) for row in cells) for j in range(len(cols))]
    lines = ["  ".join(row[j].ljust(widths[j]) for j in range(len(cols))).rstrip()
             for row in cells]
    if max_rows is not None and len(rows) > max_rows:
        lines.append(f"... and {len(rows) - max_rows} more rows (summary.csv has them all)")
    return "\n".join(lines)
