"""Lazy imports of optional dependencies, with an error that names the extra to install; the
one progress bar of long jobs (tqdm, from the [viz] extra, when it is there)."""

from __future__ import annotations

import importlib
import sys
from types import ModuleType


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` or fail with how to get it: ``pip install 'bimanual_gym[extra]'``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"{module} is needed here; install it with: pip install 'bimanual_gym[{extra}]'"
        ) from exc


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True):
    """A tqdm bar on stderr, or None when ``enabled`` is false or tqdm is not installed (long
    jobs then run without one)."""
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr)
