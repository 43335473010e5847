"""Task families: the one place where a family declares its envs, its simulated operator and
its dataset metadata.

A family (a paper's tasks sharing robots and an operator interface) registers itself with
:func:`register_family` from a module of :mod:`bimanual_gym.envs.families` (every module there
is imported with :mod:`bimanual_gym.envs`): its gym ids are registered, and the env registry,
the scripted demonstrations (:mod:`bimanual_gym.demos.scripted`) and the LeRobot export
(:mod:`bimanual_gym.demos.lerobot_export`) find it here. A new family adds one module and edits
none of those.

Callables are named ``"module:attribute"`` and imported when first used, as gym's entry points
(a family module stays light: it does not import the policies or wrappers it names).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

NAMESPACE = "bimanual_gym"


def resolve(path: str) -> Any:
    """The attribute named by ``"module:attribute"``."""
    module, sep, attribute = path.partition(":")
    if not sep or not module or not attribute:
        raise ValueError(f"expected 'module:attribute', got {path!r}")
    return getattr(importlib.import_module(module), attribute)


def env_name(env_id: str) -> str:
    """``"bimanual_gym/BoxPickPlace-v0"`` (or ``"BoxPickPlace"``) → ``"BoxPickPlace"``."""
    return env_id.split("/")[-1].removesuffix("-v0")


@dataclass(frozen=True)
class EnvEntry:
    """One env of a family: ``name`` (registered as ``bimanual_gym/<name>-v0``), its factory
    (``"module:function"``, gym's entry point) and one sentence for LeRobot's task string."""

    name: str
    factory: str
    description: str

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"env name must be an identifier, got {self.name!r}")
        if ":" not in self.factory:
            raise ValueError(f"factory must be 'module:function', got {self.factory!r}")

    @property
    def env_id(self) -> str:
        return f"{NAMESPACE}/{self.name}-v0"


@dataclass(frozen=True)
class Strategy:
    """How a simulated operator drives a family's envs: an env wrapper (``"module:Wrapper"``, or
    a tuple of them applied in order, innermost first; None: the env as made) and, for planning
    operators, a planner factory (``"module:fn"``, task → plan function)."""

    name: str
    family: str
    wrapper: str | tuple[str, ...] | None = None
    planner: str | None = None

    @property
    def wrappers(self) -> tuple[str, ...]:
        """The wrappers' names, innermost first."""
        if self.wrapper is None:
            return ()
        return (self.wrapper,) if isinstance(self.wrapper, str) else tuple(self.wrapper)

    @property
    def interface(self) -> str:
        """The family it applies to (the name the command line compares)."""
        return self.family

    def wrap(self, env: gym.Env) -> gym.Env:
        for name in self.wrappers:
            env = resolve(name)(env)
        return env

    @property
    def planner_for(self) -> Callable[[Any], Any] | None:
        return None if self.planner is None else resolve(self.planner)


@dataclass(frozen=True)
class TaskFamily:
    """A family of tasks (module docstring).

    Args:
        name: the family's name (strategies refer to it).
        paper: the seed it comes from, e.g. ``"000"``.
        robot_type: LeRobot's ``robot_type`` of its datasets.
        envs: its envs.
        strategies: its simulated operators' strategies, the default first.
        operator: ``"module:function"`` ``(env, strategy, seed, params) -> operator``, the
            simulated operator of one episode.
        env_kwargs: ``"module:function"`` ``(params) -> dict``, keyword arguments ``gym.make``
            gets unless the caller gives them (e.g. the interface calibrated for the simulated
            subject); None: none.
    """

    name: str
    paper: str
    robot_type: str
    envs: tuple[EnvEntry, ...]
    strategies: tuple[Strategy, ...]
    operator: str
    env_kwargs: str | None = None

    def __post_init__(self) -> None:
        if not self.envs or not self.strategies:
            raise ValueError(f"family {self.name!r} needs at least one env and one strategy")
        foreign = [s.name for s in self.strategies if s.family != self.name]
        if foreign:
            raise ValueError(f"family {self.name!r}: strategies {foreign} name another family")

    @property
    def default_strategy(self) -> Strategy:
        return self.strategies[0]

    def make_kwargs(self, params: Any) -> dict[str, Any]:
        return {} if self.env_kwargs is None else dict(resolve(self.env_kwargs)(params))

    def scripted_operator(self, env: gym.Env, strategy: Strategy, seed: int, params: Any):
        return resolve(self.operator)(env, strategy, seed, params)


_FAMILIES: dict[str, TaskFamily] = {}


def register_family(family: TaskFamily) -> TaskFamily:
    """Add ``family`` and register its gym ids (no ``max_episode_steps``: the env truncates at
    its task's ``time_limit_s`` itself). Registering the same family again is a no-op; a name,
    env or strategy another family has is a ``ValueError``."""
    known = _FAMILIES.get(family.name)
    if known == family:
        return family
    if known is not None:
        raise ValueError(f"a family named {family.name!r} is already registered")
    envs = {e.name for f in _FAMILIES.values() for e in f.envs}
    strategies = {s.name for f in _FAMILIES.values() for s in f.strategies}
    clash = sorted({e.name for e in family.envs} & envs) + sorted(
        {s.name for s in family.strategies} & strategies
    )
    if clash:
        raise ValueError(f"family {family.name!r}: {clash} already registered by another family")
    _FAMILIES[family.name] = family
    for entry in family.envs:
        if entry.env_id not in gym.registry:
            gym.register(entry.env_id, entry_point=entry.factory)
    return family


def families() -> tuple[TaskFamily, ...]:
    return tuple(_FAMILIES.values())


def family_of(env_id: str) -> TaskFamily:
    """The family of an env id or name; unknown names fail with the list of what exists."""
    name = env_name(env_id)
    for family in _FAMILIES.values():
        if any(e.name == name for e in family.envs):
            return family
    known = [e.name for f in _FAMILIES.values() for e in f.envs]
    raise KeyError(f"no task family has env {name!r}; envs: {known}")


def env_entry(env_id: str) -> EnvEntry:
    name = env_name(env_id)
    return next(e for e in family_of(name).envs if e.name == name)


class _View(Mapping):
    """A read-only mapping computed from the registry at each use (families registered later
    are seen)."""

    def __init__(self, items: Callable[[], dict[str, Any]]) -> None:
        self._items = items

    def __getitem__(self, key: str) -> Any:
        items = self._items()
        try:
            return items[key]
        except KeyError:
            raise KeyError(f"{key!r} not registered; registered: {list(items)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._items())

    def __len__(self) -> int:
        return len(self._items())

    def __repr__(self) -> str:
        return repr(self._items())


STRATEGIES: Mapping[str, Strategy] = _View(
    lambda: {s.name: s for f in _FAMILIES.values() for s in f.strategies}
)
TASK_DESCRIPTIONS: Mapping[str, str] = _View(
    lambda: {e.name: e.description for f in _FAMILIES.values() for e in f.envs}
)
ROBOT_TYPES: Mapping[str, str] = _View(
    lambda: {e.name: f.robot_type for f in _FAMILIES.values() for e in f.envs}
)
