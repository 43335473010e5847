"""The generated parts of docs/inputs.md: tables made from the code's own names and bindings.

docs/inputs.md is prose with generated blocks between ``<!-- begin generated: NAME -->`` and
``<!-- end generated: NAME -->``; ``python -m bimanual_gym.inputs.docs`` rewrites the blocks,
and tests/test_inputs.py fails when one is stale.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from bimanual_gym.inputs.gamepad import GAMEPAD_AXES, GAMEPAD_BUTTONS, gamepad_mapping
from bimanual_gym.inputs.lsl import myo_streams
from bimanual_gym.inputs.mediapipe_pose import joint_rules_table
from bimanual_gym.inputs.recording import TIME_COLUMN
from bimanual_gym.inputs.spacemouse import SPACEMOUSE_AXES, SPACEMOUSE_BUTTONS, spacemouse_mapping
from bimanual_gym.interface.myo_armbands import myo_layout

DOC_PATH = Path(__file__).parents[2] / "docs" / "inputs.md"
_BLOCK = re.compile(
    r"(<!-- begin generated: (?P<name>[\w-]+) -->\n)(?:.*?\n)?(<!-- end generated: (?P=name) -->)",
    re.DOTALL,
)


def _compact(names: tuple[str, ...]) -> str:
    """``left/upper_arm_imu/{w,x,y,z}`` for the channels of one group, else the names."""
    stems = {n.rsplit("/", 1)[0] for n in names}
    if len(stems) == 1:
        return f"`{stems.pop()}/{{{','.join(n.rsplit('/', 1)[1] for n in names)}}}`"
    return ", ".join(f"`{n}`" for n in names)


def lsl_streams_table() -> str:
    rows = [
        "| stream name | type | channels, in stream order | content |",
        "|---|---|---|---|",
    ]
    for s in myo_streams(emg="raw"):
        content = (
            'raw EMG, 200 Hz, int8 range → `EmgFrontEnd` (`emg="envelope"`: envelopes in [0, 1])'
            if s.raw_emg
            else "unit quaternion w, x, y, z"
        )
        rows.append(f"| `{s.name}` | `{s.type}` | {_compact(s.channels)} | {content} |")
    return "\n".join(rows)


def lsl_combined_imu_table() -> str:
    (imu,) = (s for s in myo_streams(imu="combined") if s.name == "imu")
    rows = ["| stream channel | action channel |", "|---|---|"]
    rows += [f"| {i} | `{name}` |" for i, name in enumerate(imu.channels)]
    return "\n".join(rows)


def _inputs_table(axes: tuple[str, ...], buttons: tuple[str, ...]) -> str:
    rows = ["| index | axis | button |", "|---|---|---|"]
    for i in range(max(len(axes), len(buttons))):
        axis = f"`{axes[i]}`" if i < len(axes) else ""
        button = f"`{buttons[i]}`" if i < len(buttons) else ""
        rows.append(f"| {i} | {axis} | {button} |")
    return "\n".join(rows)


def recording_header() -> str:
    return "```\n" + ",".join((TIME_COLUMN, *myo_layout().names)) + "\n```"


GENERATED: dict[str, Callable[[], str]] = {
    "lsl-streams": lsl_streams_table,
    "lsl-combined-imu": lsl_combined_imu_table,
    "gamepad-inputs": lambda: _inputs_table(GAMEPAD_AXES, GAMEPAD_BUTTONS),
    "gamepad-mapping": lambda: gamepad_mapping().markdown_table(),
    "spacemouse-inputs": lambda: _inputs_table(SPACEMOUSE_AXES, SPACEMOUSE_BUTTONS),
    "spacemouse-mapping": lambda: spacemouse_mapping().markdown_table(),
    "recording-header": recording_header,
    "webcam-joints": joint_rules_table,
}


def render(text: str) -> str:
    """``text`` with every generated block replaced by its current content."""

    def fill(match: re.Match) -> str:
        name = match.group("name")
        if name not in GENERATED:
            raise KeyError(f"unknown generated block {name!r}; known: {sorted(GENERATED)}")
        return match.group(1) + GENERATED[name]() + "\n" + match.group(3)

    return _BLOCK.sub(fill, text)


def blocks(text: str) -> set[str]:
    """Names of the generated blocks in ``text``."""
    return {m.group("name") for m in _BLOCK.finditer(text)}


if __name__ == "__main__":
    DOC_PATH.write_text(render(DOC_PATH.read_text()))
    print(f"wrote {DOC_PATH}")
