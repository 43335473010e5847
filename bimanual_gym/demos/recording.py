"""Teleop sessions on disk: every step of every episode, one file per finished episode.

A session is a folder:

    session.json            format version, env spec (id, kwargs, wrappers), channel names, fps
    episode_000000.npz      one per episode, written atomically when the episode ends

An episode file holds, per step (T steps; index 0 is the state after ``reset``):

    action            (T, n_action)  the operator channels as they arrived (raw, unsanitised)
    observation       (T+1, n_obs)   observation after reset, then after each step
    operator_state    (T, n_state)   the interface's decoded state (Myo: per arm hand pos, hand
                                     quat, s_a, gesture; haptic devices: the device commands)
    arm_targets       (T, n_ref)     references after every autonomy layer, as the controller
                                     writes them (impedance: per arm pos, quat, K 6x6 row-major;
                                     kinematic PID: pose or joint targets and flags)
    qpos, qvel        (T+1, nq/nv)   the full MuJoCo state, for exact replay checks
    reward, terminated, truncated   (T,)
    sensor_faults     (T, n_action)  True where a channel was a dropout
    frames            (T+1, H, W, 3) uint8, only when a camera is recorded
    meta              JSON: seed, success, failure, metrics, reward terms' names, ended_by
                      (an unseeded ``reset()`` is given a seed drawn from the env's random
                      stream, so every episode replays bit for bit)

Losing the episode in progress is the most an interrupt or a crash can cost: finished episodes
are complete files (written to a temporary name, then renamed), and a recorder opened on an
existing session appends after its last episode. A session only takes episodes of the env
it was started with (same spec): anything else is refused with the difference.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.demos import serialize
from bimanual_gym.rendering import RenderQuality, make_renderer

FORMAT_VERSION = 1
SESSION_FILE = "session.json"


def spec_to_dict(spec: gym.envs.registration.EnvSpec) -> dict[str, Any]:
    return {
        "id": spec.id,
        "kwargs": serialize.to_jsonable(dict(spec.kwargs)),
        "max_episode_steps": spec.max_episode_steps,
        "wrappers": [
            {
                "name": w.name,
                "entry_point": w.entry_point,
                "kwargs": serialize.to_jsonable(w.kwargs),
            }
            for w in spec.additional_wrappers
        ],
    }


def make_from_spec_dict(spec: dict[str, Any], **overrides: Any) -> gym.Env:
    """Rebuild the recorded env (and its wrapper stack); ``overrides`` go to the env factory."""
    import bimanual_gym  # noqa: F401  (registers the envs)

    base = gym.spec(spec["id"])
    kwargs = {**serialize.from_jsonable(spec["kwargs"]), **overrides}
    wrappers = tuple(
        gym.envs.registration.WrapperSpec(
            w["name"], w["entry_point"], serialize.from_jsonable(w["kwargs"])
        )
        for w in spec["wrappers"]
    )
    full = gym.envs.registration.EnvSpec(
        id=base.id,
        entry_point=base.entry_point,
        max_episode_steps=spec["max_episode_steps"],
        kwargs=kwargs,
        additional_wrappers=wrappers,
    )
    return gym.make(full)


def _operator_row(env) -> np.ndarray:
    return env.interface.state_vector(env.operator_state)


def _targets_row(env) -> np.ndarray:
    ctrl = env.controller
    return np.array(
        [v for side in env.sides for v in ctrl.reference_row(side, env.arm_targets[side])]
    )


def state_names(env) -> dict[str, tuple[str, ...]]:
    """Channel names of the recorded per-arm arrays (also LeRobot feature names): the
    interface's decoded state and the controller's references."""
    operator = tuple(n.removeprefix("operator/") for n in env.interface.state_layout.names)
    targets = tuple(n for side in env.sides for n in env.controller.reference_names(side))
    return {"operator_state": operator, "arm_targets": targets}


class SessionRecorder(gym.Wrapper):
    """Record every step of the wrapped env into a session folder (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        directory: str | os.PathLike,
        camera: str | None = None,
        width: int = 128,
        height: int = 96,
        quality: RenderQuality | None = None,
    ) -> None:
        super().__init__(env)
        if env.spec is None:
            raise ValueError("the env has no spec: create it with gym.make")
        self.directory = Path(directory)
        self.camera = camera
        u = env.unwrapped
        self._session = {
            "format_version": FORMAT_VERSION,
            "env": spec_to_dict(env.spec),
            "fps": round(1.0 / u.dt),
            "action_names": list(u.action_names),
            "observation_names": list(env.get_wrapper_attr("observation_names")),
            **{k: list(v) for k, v in state_names(u).items()},
            "camera": None
            if camera is None
            else {"name": camera, "width": width, "height": height},
            "task": u.task.name,
        }
        self._open_session()
        self._renderer = None
        if camera is not None:
            # Small recorded cameras render without shadows, reflections, multisampling and fine
            # facets unless ``quality`` asks (rendering.RenderQuality: ~20x cheaper on a CPU).
            self._renderer = make_renderer(u.model, height, width, quality)
        self._episode: dict[str, list] | None = None
        self._seed: int | None = None

    # -- session folder ------------------------------------------------------------------------
    def _open_session(self) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self.directory / SESSION_FILE
        if path.exists():
            existing = json.loads(path.read_text())
            if existing != self._session:
                diff = sorted(k for k in self._session if existing.get(k) != self._session[k])
                raise ValueError(
                    f"{self.directory} holds a session of a different env or layout "
                    f"(differs in: {', '.join(diff)}); record into a new folder"
                )
        else:
            _atomic_write(path, json.dumps(self._session, indent=1).encode())
        self.next_index = len(episode_paths(self.directory))

    # -- gym API -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._episode is not None and self._episode["action"]:
            self._save(ended_by="reset")
        if seed is None:
            # An unseeded reset would continue the env's random stream (or start one from
            # entropy), which a replay cannot reproduce: draw the episode's seed from that
            # stream instead, so it is recorded and the episode replays bit for bit.
            seed = int(self.env.unwrapped.np_random.integers(2**31 - 1))
        obs, info = self.env.reset(seed=seed, options=options)
        self._seed = seed
        self._episode = {
            key: []
            for key in (
                "action",
                "operator_state",
                "arm_targets",
                "reward",
                "terminated",
                "truncated",
                "sensor_faults",
            )
        }
        self._episode |= {"observation": [obs], "qpos": [], "qvel": [], "frames": []}
        self._snapshot()
        return obs, info

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        raw = np.array(action, dtype=np.float64, copy=True)
        obs, reward, terminated, truncated, info = self.env.step(action)
        u = self.env.unwrapped
        ep = self._episode
        ep["action"].append(raw)
        ep["observation"].append(obs)
        ep["operator_state"].append(_operator_row(u))
        ep["arm_targets"].append(_targets_row(u))
        ep["reward"].append(reward)
        ep["terminated"].append(terminated)
        ep["truncated"].append(truncated)
        faults = np.zeros(len(u.action_names), dtype=bool)
        if info["sensor_faults"]:
            index = {name: i for i, name in enumerate(u.action_names)}
            faults[[index[n] for n in info["sensor_faults"]]] = True
        ep["sensor_faults"].append(faults)
        self._snapshot()
        self._last_info = info
        if terminated or truncated:
            self._save(ended_by="terminated" if terminated else "truncated")
        return obs, reward, terminated, truncated, info

    def end_episode(self, ended_by: str = "stopped") -> None:
        """Write the episode in progress now (the source stopped), if it has any step."""
        if self._episode is not None and self._episode["action"]:
            self._save(ended_by=ended_by)
        self._episode = None

    def discard_episode(self) -> None:
        """Drop the episode in progress (e.g. after an interrupt): it will not be saved."""
        self._episode = None

    def close(self) -> None:
        if self._episode is not None and self._episode["action"]:
            self._save(ended_by="closed")
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()

    # -- internals -----------------------------------------------------------------------------
    def _snapshot(self) -> None:
        u = self.env.unwrapped
        self._episode["qpos"].append(u.data.qpos.copy())
        self._episode["qvel"].append(u.data.qvel.copy())
        if self._renderer is not None:
            self._renderer.update_scene(u.data, camera=self.camera)
            self._episode["frames"].append(self._renderer.render().copy())

    def _save(self, ended_by: str) -> Path:
        ep, info = self._episode, self._last_info
        arrays = {
            key: np.asarray(value)
            for key, value in ep.items()
            if value and not (key == "frames" and self._renderer is None)
        }
        meta = {
            "seed": self._seed,
            "success": bool(info["is_success"]),
            "failure": info["failure"],
            "metrics": info["metrics"],
            "reward_terms": list(info["reward_terms"]),
            "ended_by": ended_by,
            "steps": len(ep["action"]),
        }
        arrays["meta"] = np.array(json.dumps(serialize.to_jsonable(meta)))
        path = self.directory / f"episode_{self.next_index:06d}.npz"
        tmp = path.with_suffix(".tmp")
        with tmp.open("wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        self.next_index += 1
        self._episode = None
        return path


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def episode_paths(directory: str | os.PathLike) -> list[Path]:
    """The finished episodes of a session, in order (temporary files are ignored)."""
    return sorted(Path(directory).glob("episode_*.npz"))


@dataclass(frozen=True)
class Episode:
    """A recorded episode, loaded."""

    path: Path
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def steps(self) -> int:
        return len(self.arrays["action"])


def load_session(directory: str | os.PathLike) -> dict[str, Any]:
    path = Path(directory) / SESSION_FILE
    if not path.exists():
        raise FileNotFoundError(f"{directory} is not a recorded session (no {SESSION_FILE})")
    session = json.loads(path.read_text())
    if session.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{directory}: format version {session.get('format_version')}, "
            f"this bimanual_gym reads {FORMAT_VERSION}"
        )
    return session


def load_episode(path: str | os.PathLike) -> Episode:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "meta"}
        meta = json.loads(str(data["meta"]))
    return Episode(Path(path), arrays, meta)


def replay(directory: str | os.PathLike, episode: int) -> tuple[Episode, dict[str, np.ndarray]]:
    """Re-run a recorded episode's operator channels; returns (recorded, replayed arrays)."""
    session = load_session(directory)
    recorded = load_episode(episode_paths(directory)[episode])
    env = make_from_spec_dict(session["env"])
    obs, _ = env.reset(seed=recorded.meta["seed"])
    u = env.unwrapped
    out = {"observation": [obs], "qpos": [u.data.qpos.copy()], "qvel": [u.data.qvel.copy()]}
    for action in recorded["action"]:
        obs, *_ = env.step(action)
        out["observation"].append(obs)
        out["qpos"].append(u.data.qpos.copy())
        out["qvel"].append(u.data.qvel.copy())
    env.close()
    return recorded, {k: np.asarray(v) for k, v in out.items()}
