"""What the autonomy chain sends the robots: typed references, and the one controller protocol.

A reference is addressed by a key: a robot part's name (``"left"``, ``"base"``) or, for a
reference between two parts, :func:`spring_key` of the pair. Every controller says which
reference types it takes per key (:meth:`Controller.accepts`) and dispatches on the reference's
type through a table (:class:`Dispatch`), never an ``isinstance`` ladder; a reference of a type
the controller does not take for that key fails with the list of those it takes.

* :class:`PoseReference` — an end-effector pose in the world (+ a 6x6 or diagonal Cartesian
  stiffness for an impedance controller, 000 eq. 7-8; the deadman and the tracked halves of
  003 §V for a kinematic one);
* :class:`JointReference` — joint positions of one part (003's Omni map, 001's joint mapping);
* :class:`BaseVelocityReference` — a mobile base's planar velocity, world axes;
* :class:`BodyVelocityReference` — the same in the base's own frame (forward, sideways, yaw
  rate), as a legged robot's locomotion controller takes it (002 §IV);
* :class:`OffsetReference` — 002 eq. 1's relative-motion reference: the part's pose at the
  last anchoring plus an offset, in the frame of the part carrying it, and a gripper command;
* :class:`SpringReference` — a spring-damper between two parts' end effectors (004's coupling
  spring between the hands), executed natively by MuJoCo (a site transmission whose reference
  site is the other hand's).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from bimanual_gym.robots.parts import ArmHandles


@dataclass(frozen=True)
class PoseReference:
    """An end-effector pose in the world frame: position [m] and orientation (wxyz).

    ``stiffness``: for an impedance controller, the diagonal (6,) of K — [N/m] x3 for
    translation, then [Nm/rad] x3 — or a full symmetric positive semi-definite (6, 6) K in the
    target frame (None for a kinematic controller, which has its own gains). ``engaged`` False:
    the deadman is released, hold still (003 §IV-C); ``track_position`` / ``track_orientation``:
    which half of the pose error is active (003 §V's position and orientation modes).
    """

    pos: np.ndarray
    quat_wxyz: np.ndarray
    stiffness: np.ndarray | None = None
    engaged: bool = True
    track_position: bool = True
    track_orientation: bool = True


@dataclass(frozen=True)
class JointReference:
    """Joint positions q_d [rad] of one part, in its joint order, and the deadman.

    ``stiffness``: for an impedance controller that tracks the joint reference at the end
    effector (001 eq. 18), the (6, 6) endpoint stiffness K_b in the end effector's frame at
    q_d — [N/m] translation block, [Nm/rad] rotation block; None for a kinematic controller.
    """

    q_rad: np.ndarray
    engaged: bool = True
    stiffness: np.ndarray | None = None


@dataclass(frozen=True)
class BaseVelocityReference:
    """A planar mobile base's velocity: x, y [m/s] (world) and yaw rate [rad/s]."""

    velocity: np.ndarray


@dataclass(frozen=True)
class BodyVelocityReference:
    """A planar base's velocity in its own frame: forward, sideways [m/s] and yaw rate [rad/s]
    (what a quadruped's locomotion controller tracks; 002 §IV: "the velocity references for
    the quadrupeds being respective to the orientation of the quadruped itself")."""

    velocity: np.ndarray


@dataclass(frozen=True)
class OffsetReference:
    """002 eq. 1 on the robot's side: x_sd = x_sd^0 + offset, where x_sd^0 is the end
    effector's pose (x, y, z [m], roll, pitch, yaw [rad], in the frame of the part carrying the
    arm) when ``anchor`` last changed or the arm was last engaged; ``offset`` = μ (x_m − x_m^0)
    is the operator's scaled motion since then. ``engaged`` False: the trigger is released, the
    arm holds its last target. ``gripper_closed``: the gripper's command (None: unchanged)."""

    offset: np.ndarray
    anchor: int
    engaged: bool = True
    gripper_closed: bool | None = None


def spring_key(first: str, second: str) -> str:
    """The reference key of the spring between two parts' end effectors."""
    return f"{first}~{second}"


@dataclass(frozen=True)
class SpringReference:
    """A spring-damper pulling part ``parts[0]``'s end effector towards ``parts[1]``'s.

    The displacement is that of the first end-effector site from the second, expressed in the
    second's frame (translation [m], then the rotation vector [rad]), as MuJoCo's site
    transmission with a reference site measures it; the spring applies
    ``-stiffness (x - offset) - damping x'`` to both parts, equal and opposite. ``stiffness``
    and ``damping``: diagonals (6,) — [N/m] x3, [Nm/rad] x3; [N s/m] x3, [Nm s/rad] x3 — or full
    symmetric positive semi-definite (6, 6) matrices in the second's frame (004 §V-C's full
    3x3 K_t, K_r; the damping is applied in K's eigenbasis).
    """

    parts: tuple[str, str]
    stiffness: np.ndarray
    damping: np.ndarray
    offset: np.ndarray = field(default_factory=lambda: np.zeros(6))

    @property
    def key(self) -> str:
        return spring_key(*self.parts)


class Dispatch:
    """A table from reference type to its handler: ``dispatch(key, ref, *args)`` calls the
    handler of ``type(ref)``; an unknown type fails naming the types the key takes."""

    def __init__(self, handlers: Mapping[type, Callable[..., Any]]) -> None:
        self._handlers = dict(handlers)
        self.types = tuple(self._handlers)

    def __call__(self, key: str, reference: Any, *args: Any) -> Any:
        try:
            handler = self._handlers[type(reference)]
        except KeyError:
            taken = ", ".join(t.__name__ for t in self.types)
            raise TypeError(
                f"{key}: a {type(reference).__name__} is not a reference this controller takes "
                f"here; it takes: {taken}"
            ) from None
        return handler(key, reference, *args)


class Controller(Protocol):
    """Drives the robots' parts from references; built by the task's robots from their parts.

    ``arms``: the ids of each arm part (what observations and tests read). :meth:`command` is
    called once per operator step with one reference per key that :meth:`accepts` lists (keys
    it does not list are an error; an arm's reference is required, a base's or a spring's may
    be left out: the base stops, the spring is off).
    """

    arms: dict[str, ArmHandles]

    def accepts(self) -> dict[str, tuple[type, ...]]:
        """The reference types each key takes."""
        ...

    def reset(self, data: mujoco.MjData) -> None:
        """Hold the parts where ``data`` has them (kinematics are up to date)."""

    def command(self, data: mujoco.MjData, references: Mapping[str, Any]) -> None: ...

    def reference_names(self, key: str) -> tuple[str, ...]:
        """Names of the numbers :meth:`reference_row` writes for ``key`` (what sessions record
        and datasets export)."""
        ...

    def reference_row(self, key: str, reference: Any) -> list[float]: ...

    def reference_from_row(self, key: str, row: np.ndarray) -> Any:
        """The inverse of :meth:`reference_row` (what a policy at the autonomy hook emits)."""
        ...


def check_keys(accepts: Mapping[str, tuple[type, ...]], references: Mapping[str, Any]) -> None:
    """Every key of ``references`` is one the controller takes (a misspelt part name would
    otherwise be ignored in silence)."""
    unknown = [k for k in references if k not in accepts]
    if unknown:
        raise KeyError(f"no robot part or spring {unknown}; the controller takes {tuple(accepts)}")
