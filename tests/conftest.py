"""Test set-up: off-screen rendering on the CPU (Mesa EGL) unless the caller chose otherwise, and
the one Lab Streaming Layer fixture of every LSL test (liblsl reads its configuration once, at
its first use in the process, so the loopback configuration is set for the whole session)."""

import importlib
import os
import sys

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


@pytest.fixture(scope="session")
def pylsl(tmp_path_factory):
    """pylsl with liblsl configured for the loopback only (LSL traffic never leaves the machine);
    skips without the 'lsl' extra, or when something imported pylsl before this fixture could
    configure it."""
    if sys.modules.get("pylsl") is not None and not os.environ.get("LSLAPICFG"):
        pytest.skip("pylsl was imported before the loopback configuration could be set")
    from bimanual_gym.inputs import write_loopback_config

    config = write_loopback_config(
        tmp_path_factory.mktemp("lsl") / "lsl_api.cfg",
        session_id=f"bimanual_gym_test_{os.getpid()}",
        log_level=-3,  # the inlets' "transmission broke off" notices when outlets close
    )
    previous = os.environ.get("LSLAPICFG")
    os.environ["LSLAPICFG"] = str(config)
    try:
        module = importlib.import_module("pylsl")
    except ImportError:
        pytest.skip("pylsl is not installed (extra 'lsl')")
    yield module
    if previous is None:
        os.environ.pop("LSLAPICFG", None)
    else:
        os.environ["LSLAPICFG"] = previous
