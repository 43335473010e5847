"""JSON for the things that define an env: nested frozen dataclasses, tuples, numpy scalars.

A dataclass becomes ``{"__dataclass__": "module:QualName", field: value, ...}`` so that a
recording can rebuild the exact env (its interface calibration, task and controller configs).
Only classes inside this package are rebuilt.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

_PACKAGE = "bimanual_gym"


def to_jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        out = {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}"}
        for f in dataclasses.fields(value):
            out[f.name] = to_jsonable(getattr(value, f.name))
        return out
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"cannot serialise {type(value).__name__} ({value!r})")


def from_jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        if "__dataclass__" in value:
            module, _, name = value["__dataclass__"].partition(":")
            if not module.startswith(_PACKAGE):
                raise ValueError(f"refusing to build {module}:{name} (not a {_PACKAGE} class)")
            cls = getattr(importlib.import_module(module), name)
            kwargs = {}
            for f in dataclasses.fields(cls):
                if f.name in value:
                    v = from_jsonable(value[f.name])
                    kwargs[f.name] = tuple(_tuples(v)) if isinstance(v, list) else v
            return cls(**kwargs)
        return {k: from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    return value


def _tuples(v: list) -> list:
    return [tuple(_tuples(x)) if isinstance(x, list) else x for x in v]


def dumps(value: Any) -> str:
    return json.dumps(to_jsonable(value), sort_keys=True)


def loads(text: str) -> Any:
    return from_jsonable(json.loads(text))


def save_env_kwargs(path: str | os.PathLike, **kwargs: Any) -> Path:
    """Write gym.make keyword arguments (e.g. ``operator=MyoConfig(...)``, a subject's
    calibration) as JSON, for ``bimanual-gym collect --env-kwargs``; returns the path."""
    path = Path(path)
    path.write_text(json.dumps(to_jsonable(kwargs), indent=1, sort_keys=True))
    return path


def load_env_kwargs(path: str | os.PathLike) -> dict[str, Any]:
    """The keyword arguments :func:`save_env_kwargs` wrote."""
    kwargs = loads(Path(path).read_text())
    if not isinstance(kwargs, dict):
        raise ValueError(f"{path}: needs a JSON object of gym.make keyword arguments")
    return kwargs
