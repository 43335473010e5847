"""Off-screen rendering that works without set-up: the OpenGL backend and cheap camera frames.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and without it uses GLFW,
which needs a display: on a headless machine the first frame then fails with a GLFW error and
``mujoco.FatalError: an OpenGL platform library has not been loaded``. So ``import
bimanual_gym`` calls :func:`configure` before anything imports ``mujoco``:

- a ``MUJOCO_GL`` the user set is kept (``PYOPENGL_PLATFORM`` is set to match when unset);
- with a display (``DISPLAY`` / ``WAYLAND_DISPLAY``), or off Linux, MuJoCo's default stays;
- otherwise EGL, then OSMesa, is probed through ``ctypes`` (the library loads and a display /
  context can be created, ~35 ms; no OpenGL context is made) and the first that works is
  written to ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM``.

When ``mujoco`` was imported before ``bimanual_gym`` (so it already settled on GLFW), the
first :func:`make_renderer` installs the probed backend's context class in MuJoCo's renderer
instead. When no backend works, rendering (never the import) fails with one line that says how
to fix it (:class:`RenderingUnavailableError`).

Camera frames go through :func:`make_renderer` with a :class:`RenderQuality`: on a CPU
renderer (Mesa's llvmpipe) shadows, reflections, 4x multisampling and finely faceted round
shapes make up most of a small frame's cost (128 x 96 BoxPickPlace: 245-262 ms with MuJoCo's
defaults, 10-12 ms without, on the loaded 2-core machine, ``scripts/benchmark_camera.py``), so
frames smaller than 640 x 480 leave them out unless asked for (``RenderQuality.full()``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
import sys
import warnings
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import mujoco

# Tried in this order without a display: EGL (GPU or Mesa's software EGL), then OSMesa.
HEADLESS_BACKENDS = ("egl", "osmesa")
# MUJOCO_GL values MuJoCo itself accepts on Linux (mujoco.rendering.classic.gl_context).
MUJOCO_GL_VALUES = ("glfw", "egl", "osmesa", "glx", "enable", "enabled", "on", "true", "1", "")
MUJOCO_GL_OFF = ("disable", "disabled", "off", "false", "0")
# The fix, in the one-line errors: when bimanual_gym chose, and when the user's MUJOCO_GL fails.
FIX = (
    "install Mesa's EGL or OSMesa (apt-get install libegl1 or libosmesa6), or set MUJOCO_GL "
    "to a backend that works here (egl, osmesa; glfw needs a display)"
)
FIX_USER = (
    "unset MUJOCO_GL to let bimanual_gym pick EGL or OSMesa, or set it to one that works here "
    "(egl, osmesa; glfw needs a display)"
)


class RenderingUnavailableError(RuntimeError):
    """No OpenGL backend can render here; the message is one line with the fix."""


@dataclass(frozen=True)
class GlChoice:
    """The backend in force: ``backend`` is MUJOCO_GL's value (None when nothing works),
    ``source`` why (``user``, ``display``, ``default`` off Linux, ``probed``), ``failures`` the
    backends that were probed and failed, with the reason."""

    backend: str | None
    source: str
    failures: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.source not in ("user", "display", "default", "probed"):
            raise ValueError(f"unknown source {self.source!r}")

    def error(self) -> RenderingUnavailableError:
        tried = "; ".join(f"{b}: {why}" for b, why in self.failures) or "nothing to try"
        return RenderingUnavailableError(
            f"no OpenGL backend for off-screen rendering (no display; tried {tried}): {FIX}"
        )


def _probe_egl() -> None:
    """EGL works when a device display initialises (what ``mujoco.egl`` does first)."""
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError as exc:
        raise RuntimeError(f"cannot load {name}") from exc
    get_proc = lib.eglGetProcAddress
    get_proc.restype, get_proc.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    query, display_of = get_proc(b"eglQueryDevicesEXT"), get_proc(b"eglGetPlatformDisplayEXT")
    if not query or not display_of:
        raise RuntimeError("no EGL device extension")
    query_devices = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query)
    get_display = ctypes.CFUNCTYPE(
        ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p
    )(display_of)
    lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    devices, count = (ctypes.c_void_p * 16)(), ctypes.c_int()
    if not query_devices(16, devices, ctypes.byref(count)) or count.value == 0:
        raise RuntimeError("no EGL device")
    egl_platform_device_ext = 0x313F
    for i in range(count.value):
        display = get_display(egl_platform_device_ext, devices[i], None)
        # Left initialised: a device display is one per process, and terminating it would
        # break a context MuJoCo already made on it (initialising twice is allowed).
        if display and lib.eglInitialize(display, None, None):
            return
    raise RuntimeError(f"none of {count.value} EGL device(s) initialises")


def _probe_osmesa() -> None:
    """OSMesa works when its library loads and creates a context."""
    name = ctypes.util.find_library("OSMesa")
    if name is None:
        raise RuntimeError("libOSMesa not found")
    lib = ctypes.CDLL(name)
    lib.OSMesaCreateContextExt.restype = ctypes.c_void_p
    lib.OSMesaCreateContextExt.argtypes = [
        ctypes.c_uint,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_void_p,
    ]
    lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
    gl_rgba = 0x1908
    context = lib.OSMesaCreateContextExt(gl_rgba, 24, 8, 0, None)
    if not context:
        raise RuntimeError("OSMesaCreateContextExt failed")
    lib.OSMesaDestroyContext(context)


PROBES: dict[str, Callable[[], None]] = {"egl": _probe_egl, "osmesa": _probe_osmesa}


def choose_backend(
    environ: Mapping[str, str],
    system: str = platform.system(),
    probes: Mapping[str, Callable[[], None]] = PROBES,
) -> GlChoice:
    """Which MUJOCO_GL to use (module docstring); ``probes`` raise when a backend fails."""
    user = environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        return GlChoice(user, "user")
    if system != "Linux":
        return GlChoice("", "default")  # macOS (CGL) and Windows (WGL) render without set-up
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return GlChoice("", "display")
    failures = []
    for backend in HEADLESS_BACKENDS:
        try:
            probes[backend]()
        except Exception as exc:  # a probe fails in many ways (OSError, ctypes, ...)
            failures.append((backend, str(exc) or type(exc).__name__))
        else:
            return GlChoice(backend, "probed", tuple(failures))
    return GlChoice(None, "probed", tuple(failures))


def configure(
    environ: MutableMapping[str, str] = os.environ,
    probes: Mapping[str, Callable[[], None]] = PROBES,
) -> GlChoice:
    """Choose the backend and write it to ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` (module
    docstring). Called by ``import bimanual_gym``; a user's own ``MUJOCO_GL`` is kept."""
    choice = choose_backend(environ, probes=probes)
    if choice.source == "user" and choice.backend not in (*MUJOCO_GL_VALUES, *MUJOCO_GL_OFF):
        # MuJoCo refuses it when imported (a RuntimeError from inside its import): say it here.
        raise RenderingUnavailableError(
            f"MUJOCO_GL={choice.backend!r} is not a backend MuJoCo knows "
            f"({', '.join(v for v in MUJOCO_GL_VALUES[:4])}): unset it or pick one of those"
        )
    if choice.backend and choice.source == "probed":
        environ["MUJOCO_GL"] = choice.backend
    if choice.backend in HEADLESS_BACKENDS:
        environ.setdefault("PYOPENGL_PLATFORM", choice.backend)
    return choice


def _mujoco_gl_context():
    """MuJoCo's module that holds the renderer's GL context class."""
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # MuJoCo < 3.4 keeps it at the top level
        from mujoco import gl_context
    return gl_context


def _install_backend(choice: GlChoice) -> None:
    """Make MuJoCo's renderer use ``choice``'s backend, when ``mujoco`` was imported before
    ``bimanual_gym`` and settled on GLFW without a display."""
    if choice.backend is None and choice.source == "probed":
        raise choice.error()
    if choice.source != "probed":
        return
    gl_context = _mujoco_gl_context()
    if getattr(gl_context, "_MUJOCO_GL", choice.backend) == choice.backend:
        return  # mujoco was imported after configure(): it uses the backend already
    platform_now = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    if "OpenGL.platform" in sys.modules and platform_now not in ("", choice.backend):
        raise RenderingUnavailableError(
            f"PyOpenGL was loaded for {platform_now!r} before bimanual_gym could choose "
            f"{choice.backend}: set MUJOCO_GL={choice.backend} "
            f"PYOPENGL_PLATFORM={choice.backend} before starting Python"
        )
    os.environ["PYOPENGL_PLATFORM"] = choice.backend
    if choice.backend == "egl":
        from mujoco.egl import GLContext
    else:
        from mujoco.osmesa import GLContext
    gl_context.GLContext = GLContext
    gl_context._MUJOCO_GL = choice.backend


@dataclass(frozen=True)
class RenderQuality:
    """What a frame costs beyond the scene itself: MuJoCo's shadow and reflection scene flags,
    the offscreen buffer's multisampling and the tessellation of spheres, capsules and
    cylinders (the model's ``vis.quality.offsamples``, ``numslices`` / ``numstacks``, set while
    the renderer's context is created, which is when MuJoCo reads them; None: the model's own,
    MuJoCo's defaults 4 and 28 / 16)."""

    shadows: bool
    reflections: bool
    multisamples: int | None
    slices_stacks: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.multisamples is not None and self.multisamples < 0:
            raise ValueError(f"multisamples must be >= 0, got {self.multisamples}")
        if self.slices_stacks is not None and min(self.slices_stacks) < 3:
            raise ValueError(f"slices and stacks must be >= 3, got {self.slices_stacks}")

    def model_settings(self) -> dict[str, int]:
        """The ``model.vis.quality`` fields this quality sets while a context is created."""
        out = {} if self.multisamples is None else {"offsamples": self.multisamples}
        if self.slices_stacks is not None:
            out |= dict(zip(("numslices", "numstacks"), self.slices_stacks, strict=True))
        return out

    # Frames smaller than this get the cheap settings by default.
    SMALL_FRAME_PIXELS = 640 * 480

    @classmethod
    def full(cls) -> RenderQuality:
        """MuJoCo's defaults: shadows, reflections, the model's multisampling."""
        return cls(shadows=True, reflections=True, multisamples=None)

    @classmethod
    def cheap(cls) -> RenderQuality:
        """Geometry and lighting only, round shapes from 16 x 8 facets instead of 28 x 16 (a
        CPU renderer's cost is mostly what this leaves out; at 128 x 96 the coarser facets
        change a pixel by 0.8 / 255 on average, and halve the frame's time)."""
        return cls(shadows=False, reflections=False, multisamples=0, slices_stacks=(16, 8))

    @classmethod
    def default_for(cls, height: int, width: int) -> RenderQuality:
        """Cheap below 640 x 480 (cameras recorded for learning), full from there (pictures)."""
        return cls.cheap() if height * width < cls.SMALL_FRAME_PIXELS else cls.full()


def make_renderer(
    model: mujoco.MjModel, height: int, width: int, quality: RenderQuality | None = None
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` on the backend :func:`configure` chose, with ``quality``
    (default :meth:`RenderQuality.default_for` the size); one-line error when none works."""
    import mujoco

    import bimanual_gym

    _install_backend(bimanual_gym.GL)
    quality = quality or RenderQuality.default_for(height, width)
    settings = quality.model_settings()
    saved = {name: getattr(model.vis.quality, name) for name in settings}
    for name, value in settings.items():
        setattr(model.vis.quality, name, value)
    # A failing backend may warn first (GLFW: "the DISPLAY environment variable is missing"):
    # held back, that warning becomes the error's reason; after a success it is passed on.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            renderer = mujoco.Renderer(model, height=height, width=width)
        except ValueError:  # a frame larger than the model's offscreen buffer: MuJoCo says so
            raise
        except Exception as exc:  # the backends fail with FatalError, GLError, ImportError...
            failure = exc
        else:
            failure = None
        finally:
            for name, value in saved.items():  # only the renderer's context reads them
                setattr(model.vis.quality, name, value)
    if failure is None:
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    else:
        backend = os.environ.get("MUJOCO_GL") or "glfw"
        first = [str(w.message) for w in caught] + [str(failure).strip(), type(failure).__name__]
        reason = next(line for text in first for line in text.splitlines() if line.strip())
        reason = reason if len(reason) <= 120 else reason[:117] + "..."
        fix = FIX_USER if bimanual_gym.GL.source == "user" else FIX
        raise RenderingUnavailableError(
            f"cannot render with MUJOCO_GL={backend} ({reason}): {fix}"
        ) from failure
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = quality.shadows
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = quality.reflections
    return renderer
