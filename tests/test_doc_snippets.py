"""Every ```python block of README.md and docs/*.md runs as written.

The blocks of one file run in order in one namespace, as a reader would run the page top to
bottom (a later block may use what an earlier one made), in a scratch working directory. A block
that needs hardware or a live stream cannot run here: its first line is a visible comment
``# docs-test: skip (<why>)`` and the test reports it as skipped, with the reason. Keep such
blocks few: most needs can be met with a stand-in (a recorded file, the simulated subject).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import gymnasium as gym
import pytest

ROOT = Path(__file__).parents[1]
BLOCK = re.compile(r"^```python[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
SKIP = re.compile(r"#\s*docs-test:\s*skip\s*\((?P<why>[^)]+)\)")


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(first line number, code) of each ```python block."""
    return [(text[: m.start()].count("\n") + 2, m.group(1)) for m in BLOCK.finditer(text)]


PAGES = [
    page
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    if python_blocks(page.read_text())
]


def test_blocks_are_found():
    text = "a\n```python\nx = 1\n```\nb\n```bash\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == [(3, "x = 1\n"), (10, "y = 2\n")]
    assert ROOT / "README.md" in PAGES and ROOT / "docs" / "architecture.md" in PAGES


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_python_block_runs(page, tmp_path, monkeypatch):
    blocks = python_blocks(page.read_text())
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__docs__"}
    skipped = []
    for line, code in blocks:
        first = code.lstrip().splitlines()[0] if code.strip() else ""
        skip = SKIP.match(first)
        if skip:
            skipped.append(f"line {line}: {skip.group('why')}")
            continue
        where = f"{page.relative_to(ROOT)}:{line}"
        try:
            exec(compile(code, where, "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"the block at {where} fails: {exc!r}") from exc
    for env in [v for v in namespace.values() if isinstance(v, gym.Env)]:
        env.close()
    if skipped:
        pytest.skip(f"{page.name}: ran {len(blocks) - len(skipped)}, skipped {'; '.join(skipped)}")
    assert os.getcwd() == str(tmp_path)
