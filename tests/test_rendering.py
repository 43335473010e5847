"""The OpenGL backend is chosen before MuJoCo first renders; a failure is one line with the fix."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bimanual_gym import rendering
from bimanual_gym.rendering import GlChoice, RenderQuality, choose_backend

ROOT = Path(__file__).parents[1]
RENDER = (
    "import gymnasium as gym, bimanual_gym\n"
    "env = gym.make('bimanual_gym/BoxPickPlace-v0', render_mode='rgb_array', width=64, height=48)\n"
    "env.reset(seed=0)\n"
    "frame = env.render()\n"
    "print(bimanual_gym.GL.backend, frame.shape, float(frame.std()))\n"
)


def _run(code: str, **env_vars: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.pop("MUJOCO_GL", None)
    env.pop("PYOPENGL_PLATFORM", None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env |= {k: v for k, v in env_vars.items() if v is not None}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


def _works(name: str) -> bool:
    try:
        rendering.PROBES[name]()
    except Exception:
        return False
    return True


def _fails(why: str):
    def probe() -> None:
        raise RuntimeError(why)

    return probe


def _ok() -> None:
    pass


def test_a_users_backend_is_kept():
    assert choose_backend({"MUJOCO_GL": "OSMesa "}, "Linux", {}) == GlChoice("osmesa", "user")


def test_with_a_display_mujocos_default_stays():
    assert choose_backend({"DISPLAY": ":0"}, "Linux", {}) == GlChoice("", "display")
    assert choose_backend({}, "Darwin", {}) == GlChoice("", "default")


def test_without_a_display_egl_then_osmesa():
    both = {"egl": _ok, "osmesa": _ok}
    assert choose_backend({}, "Linux", both).backend == "egl"
    no_egl = {"egl": _fails("no libEGL"), "osmesa": _ok}
    assert choose_backend({}, "Linux", no_egl) == GlChoice(
        "osmesa", "probed", (("egl", "no libEGL"),)
    )


def test_no_backend_is_one_line_with_the_fix():
    choice = choose_backend({}, "Linux", {"egl": _fails("no libEGL"), "osmesa": _fails("none")})
    assert choice.backend is None
    message = str(choice.error())
    assert "\n" not in message
    assert "egl: no libEGL" in message and "osmesa: none" in message
    assert "apt-get install" in message and "MUJOCO_GL" in message


def test_configure_writes_both_variables_and_keeps_the_users():
    environ: dict[str, str] = {}
    choice = rendering.configure(environ, {"egl": _fails("no libEGL"), "osmesa": _ok})
    assert choice.backend == "osmesa"
    assert environ == {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    nothing: dict[str, str] = {}
    rendering.configure(nothing, {"egl": _fails("no"), "osmesa": _fails("no")})
    assert nothing == {}  # MuJoCo's default stays; rendering then fails with the fix
    mine = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    rendering.configure(mine)
    assert mine == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    with pytest.raises(rendering.RenderingUnavailableError, match="not a backend MuJoCo knows"):
        rendering.configure({"MUJOCO_GL": "vulkan"})


@pytest.mark.skipif(not _works("egl"), reason="no EGL here")
@pytest.mark.parametrize("mujoco_first", [False, True])
def test_renders_with_no_display_and_no_mujoco_gl(mujoco_first):
    code = ("import mujoco\n" if mujoco_first else "") + RENDER
    result = _run(code)
    assert result.returncode == 0, result.stderr
    backend, *_, std = result.stdout.split()
    assert backend == "egl" and float(std) > 1.0  # a picture, not a blank frame


@pytest.mark.parametrize(
    "backend",
    [
        "glfw",  # no display
        pytest.param(
            "osmesa", marks=pytest.mark.skipif(_works("osmesa"), reason="OSMesa works here")
        ),
    ],
)
def test_an_impossible_backend_is_one_line_from_the_cli(tmp_path, backend):
    code = (
        "import sys\nfrom bimanual_gym.cli import main\n"
        f"sys.exit(main(['collect', '--episodes', '1', '--out', {str(tmp_path / 's')!r},"
        " '--camera', 'overview']))\n"
    )
    result = _run(code, MUJOCO_GL=backend)
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("bimanual-gym: error: "), result.stderr
    assert f"MUJOCO_GL={backend}" in lines[0] and "unset MUJOCO_GL" in lines[0]
    assert not (tmp_path / "s").exists()


def test_small_frames_are_cheap_unless_asked():
    assert RenderQuality.cheap().model_settings() == {
        "offsamples": 0,
        "numslices": 16,
        "numstacks": 8,
    }
    assert RenderQuality.full().model_settings() == {}
    with pytest.raises(ValueError, match="slices and stacks"):
        RenderQuality(False, False, 0, (2, 8))
    assert RenderQuality.default_for(96, 128) == RenderQuality.cheap()
    assert RenderQuality.default_for(480, 640) == RenderQuality.full()
    env = gym.make("bimanual_gym/BoxPickPlace-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        renderer = env.unwrapped.renderer
    except rendering.RenderingUnavailableError as exc:
        pytest.skip(str(exc))
    import mujoco

    assert not renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
    assert not renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION]
    vis = env.unwrapped.model.vis.quality
    before = (vis.offsamples, vis.numslices, vis.numstacks)
    assert before == (4, 28, 16)  # MuJoCo's defaults; the cheap renderer did not keep its own
    full = rendering.make_renderer(env.unwrapped.model, 48, 64, RenderQuality.full())
    assert full.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
    assert (vis.offsamples, vis.numslices, vis.numstacks) == before
    for r in (renderer, full):
        r.update_scene(env.unwrapped.data, camera="overview")
    cheap_frame, full_frame = renderer.render(), full.render()
    assert cheap_frame.std() > 1.0 and not np.array_equal(cheap_frame, full_frame)
    full.close()
    env.close()
