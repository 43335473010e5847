"""The task families, one module each; every module here is imported with
:mod:`bimanual_gym.envs` and registers its family (:mod:`bimanual_gym.envs.registry`)."""

from __future__ import annotations

import importlib
import pkgutil


def import_all() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        importlib.import_module(f"{__name__}.{info.name}")
