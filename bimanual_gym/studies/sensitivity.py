"""Writing a study's sensitivity table: its rows as ``sensitivity.csv`` and the study's own
markdown rendering of them as ``sensitivity.md``."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path


def write_table(rows: Sequence[dict], markdown: str, out: Path) -> Path:
    """``sensitivity.csv`` (one line per row, the first row's keys as columns) and
    ``sensitivity.md`` (``markdown``) in ``out``; returns the markdown's path."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "sensitivity.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    path = out / "sensitivity.md"
    path.write_text(markdown + "\n")
    return path
