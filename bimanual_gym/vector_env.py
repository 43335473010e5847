"""A vector env for RL that scales with cores: worker processes that each step several envs per
message and exchange the arrays through shared memory.

Gymnasium's ``AsyncVectorEnv`` sends every env's action and observation through a pipe, one
env per process: on this project's envs (~0.5 ms a step) the round trip costs about as much as
the step. :class:`SharedMemoryVectorEnv` gives each worker a contiguous block of sub-envs; a
step is one short message per worker ("step"), the actions and the observations, rewards and
flags lie in shared buffers that both sides see (no copies through the pipe), and only the info
dicts travel pickled (``info_keys`` narrows them to what a learner reads).

It is a ``gymnasium.vector.VectorEnv`` (batched spaces, ``reset(seed=...)`` seeding sub-env i
with ``seed + i``, ``options["reset_mask"]``, infos batched with their ``_key`` masks) with
Gymnasium's default autoreset mode (``NEXT_STEP``: the step after an episode's end resets that
sub-env and returns its first observation with reward 0), so it returns what
``gymnasium.vector.SyncVectorEnv`` returns, bit for bit (tests/test_vector_env.py), whatever
the number of workers. :func:`as_sb3` adapts it to stable-baselines3's ``VecEnv``.

Only flat ``Box`` observation and action spaces (every env of this package) are supported.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

EnvFn = Callable[[], gym.Env]


def _array(raw, dtype: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    return np.frombuffer(raw, dtype=dtype, count=int(np.prod(shape))).reshape(shape)


def _buffers(ctx, n: int, obs_space: gym.spaces.Box, act_space: gym.spaces.Box) -> dict:
    layout = {
        "obs": (np.dtype(obs_space.dtype), (n, *obs_space.shape)),
        "act": (np.dtype(act_space.dtype), (n, *act_space.shape)),
        "rew": (np.dtype(np.float64), (n,)),
        "term": (np.dtype(np.bool_), (n,)),
        "trunc": (np.dtype(np.bool_), (n,)),
    }
    return {
        k: (ctx.RawArray("b", max(1, dt.itemsize * int(np.prod(shape)))), dt, shape)
        for k, (dt, shape) in layout.items()
    }


def _worker(
    fns: Sequence[EnvFn],
    first: int,
    buffers: dict,
    pipe,
    info_keys: tuple[str, ...] | None,
) -> None:
    """Step sub-envs ``first .. first + len(fns) - 1`` on command; arrays in ``buffers``."""
    arrays = {k: _array(raw, dt, shape) for k, (raw, dt, shape) in buffers.items()}
    envs = [fn() for fn in fns]
    local = slice(first, first + len(envs))
    obs, act, rew = arrays["obs"][local], arrays["act"][local], arrays["rew"][local]
    term, trunc = arrays["term"][local], arrays["trunc"][local]
    autoreset = np.zeros(len(envs), dtype=bool)

    def pick(info: dict) -> dict:
        return info if info_keys is None else {k: info[k] for k in info_keys if k in info}

    try:
        while True:
            command, payload = pipe.recv()
            try:
                if command == "step":
                    infos = []
                    for j, env in enumerate(envs):
                        if autoreset[j]:
                            obs[j], info = env.reset()
                            rew[j], term[j], trunc[j] = 0.0, False, False
                        else:
                            obs[j], rew[j], term[j], trunc[j], info = env.step(act[j].copy())
                        infos.append(pick(info))
                    autoreset[:] = term | trunc
                    pipe.send(("ok", infos))
                elif command == "reset":
                    seeds, options, mask = payload
                    infos = []
                    for j, env in enumerate(envs):
                        if mask is not None and not mask[j]:
                            infos.append({})
                            continue
                        obs[j], info = env.reset(seed=seeds[j], options=options)
                        term[j] = trunc[j] = autoreset[j] = False
                        infos.append(pick(info))
                    pipe.send(("ok", infos))
                elif command == "call":
                    name, args, kwargs = payload
                    values = []
                    for env in envs:
                        attr = env.get_wrapper_attr(name)
                        values.append(attr(*args, **kwargs) if callable(attr) else attr)
                    pipe.send(("ok", values))
                elif command == "close":
                    pipe.send(("ok", None))
                    break
                else:
                    raise ValueError(f"unknown command {command!r}")
            except Exception:
                pipe.send(("error", traceback.format_exc()))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        for env in envs:
            env.close()


class SharedMemoryVectorEnv(VectorEnv):
    """``len(env_fns)`` sub-envs on ``workers`` processes (module docstring).

    ``workers``: processes (default: one per sub-env up to the CPUs); sub-env i runs on worker
    ``i * workers // num_envs`` (contiguous blocks, as even as they divide). ``info_keys``:
    only these keys of each sub-env's info (none: all of them). ``context``: the
    multiprocessing start method (``"spawn"`` by default: MuJoCo's rendering contexts and
    threads do not survive ``fork``), so ``env_fns`` must pickle (module-level functions or
    objects such as :func:`make_shared_memory_vec`'s, not lambdas).
    """

    def __init__(
        self,
        env_fns: Sequence[EnvFn],
        workers: int | None = None,
        info_keys: Sequence[str] | None = None,
        context: str = "spawn",
    ) -> None:
        env_fns = list(env_fns)
        if not env_fns:
            raise ValueError("SharedMemoryVectorEnv needs at least one env factory")
        n = len(env_fns)
        workers = min(n, workers or mp.cpu_count())
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        probe = env_fns[0]()
        obs_space, act_space = probe.observation_space, probe.action_space
        self.metadata = {**probe.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = probe.render_mode
        self.spec = probe.spec
        probe.close()
        for name, space in (("observation", obs_space), ("action", act_space)):
            if not isinstance(space, gym.spaces.Box):
                raise TypeError(
                    f"SharedMemoryVectorEnv takes Box spaces; the {name} space is {space}"
                )
        self.num_envs = n
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.observation_space = batch_space(obs_space, n)
        self.action_space = batch_space(act_space, n)
        self.autoreset_mode = AutoresetMode.NEXT_STEP
        ctx = mp.get_context(context)
        buffers = _buffers(ctx, n, obs_space, act_space)
        self._arrays = {k: _array(raw, dt, shape) for k, (raw, dt, shape) in buffers.items()}
        bounds = [i * n // workers for i in range(workers + 1)]
        self._blocks = [slice(a, b) for a, b in itertools.pairwise(bounds)]
        self._pipes, self._procs = [], []
        keys = None if info_keys is None else tuple(info_keys)
        for block in self._blocks:
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(env_fns[block], block.start, buffers, child, keys),
                daemon=True,
            )
            proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
        self._closed = False

    # -- protocol ------------------------------------------------------------------------------
    def _exchange(self, messages: Sequence[tuple[str, Any]]) -> list[Any]:
        for pipe, message in zip(self._pipes, messages, strict=True):
            pipe.send(message)
        replies = [pipe.recv() for pipe in self._pipes]
        errors = [payload for status, payload in replies if status == "error"]
        if errors:
            raise RuntimeError(f"a SharedMemoryVectorEnv worker failed:\n{errors[0]}")
        return [payload for _, payload in replies]

    def _batched_infos(self, per_worker: list[list[dict]]) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for block, worker_infos in zip(self._blocks, per_worker, strict=True):
            for i, info in zip(range(block.start, block.stop), worker_infos, strict=True):
                if info:
                    infos = self._add_info(infos, info, i)
        return infos

    # -- gymnasium VectorEnv -------------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"{len(seeds)} seeds for {n} sub-envs")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with a True"
                )
        messages = [
            ("reset", (seeds[b], options or None, None if mask is None else mask[b]))
            for b in self._blocks
        ]
        infos = self._batched_infos(self._exchange(messages))
        return self._arrays["obs"].copy(), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        np.copyto(self._arrays["act"], np.asarray(actions).reshape(self._arrays["act"].shape))
        infos = self._batched_infos(self._exchange([("step", None)] * len(self._pipes)))
        a = self._arrays
        return a["obs"].copy(), a["rew"].copy(), a["term"].copy(), a["trunc"].copy(), infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name`` of every sub-env (called with the arguments when callable), in order."""
        replies = self._exchange([("call", (name, args, kwargs))] * len(self._pipes))
        return tuple(v for values in replies for v in values)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return self.call(name)

    def close_extras(self, **kwargs: Any) -> None:
        if self._closed:
            return
        self._closed = True
        for pipe in self._pipes:
            try:
                pipe.send(("close", None))
                pipe.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()


def make_shared_memory_vec(
    env_id: str,
    num_envs: int,
    workers: int | None = None,
    info_keys: Sequence[str] | None = None,
    **make_kwargs: Any,
) -> SharedMemoryVectorEnv:
    """``num_envs`` copies of ``gym.make(env_id, **make_kwargs)`` (cf. ``gym.make_vec``)."""
    return SharedMemoryVectorEnv(
        [_Maker(env_id, make_kwargs) for _ in range(num_envs)], workers, info_keys
    )


class _Maker:
    """A picklable env factory (spawned workers import it by name)."""

    def __init__(self, env_id: str, kwargs: dict[str, Any]) -> None:
        self.env_id, self.kwargs = env_id, kwargs

    def __call__(self) -> gym.Env:
        import bimanual_gym  # noqa: F401  (registers the envs in a spawned worker)

        return gym.make(self.env_id, **self.kwargs)


def as_sb3(vec_env: VectorEnv):
    """stable-baselines3's ``VecEnv`` over a Gymnasium vector env (NEXT_STEP autoreset): SB3
    expects the episode's last observation in ``infos[i]["terminal_observation"]`` and the
    next episode's first one in the returned array, so an episode's end is stepped through
    once more here to fetch its reset (needs the [rl] extra)."""
    from bimanual_gym._extras import require

    vec = require("stable_baselines3.common.vec_env", "rl")
    return _sb3_class(vec.VecEnv)(vec_env)


def _sb3_class(base: type) -> type:
    class GymnasiumVecEnv(base):
        def __init__(self, venv: VectorEnv) -> None:
            self.venv = venv
            super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
            self._actions: np.ndarray | None = None
            self._seed: int | None = None

        def reset(self) -> np.ndarray:
            obs, _ = self.venv.reset(seed=self._seed)
            self._seed = None
            return obs

        def seed(self, seed: int | None = None):
            self._seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self):
            obs, rew, term, trunc, info = self.venv.step(self._actions)
            done = term | trunc
            infos = [_unbatch(info, i) for i in range(self.num_envs)]
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            if done.any():  # NEXT_STEP: one more step resets the ended sub-envs only
                reset_obs, _ = self.venv.reset(options={"reset_mask": done})
                obs[done] = reset_obs[done]
            return obs, rew.astype(np.float32), done, infos

        def close(self) -> None:
            self.venv.close()

        def get_attr(self, attr_name: str, indices=None) -> list[Any]:
            values = list(self.venv.call(attr_name)) if hasattr(self.venv, "call") else []
            return [values[i] for i in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
            raise NotImplementedError("set_attr: not supported over a Gymnasium vector env")

        def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
            values = list(self.venv.call(method_name, *args, **kwargs))
            return [values[i] for i in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

    return GymnasiumVecEnv


def _unbatch(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Sub-env i's entries of a batched Gymnasium info dict."""
    out = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        if mask is not None and not mask[i]:
            continue  # sub-env i did not report this key (e.g. Monitor's "episode" mid-episode)
        out[key] = _unbatch(value, i) if isinstance(value, dict) else value[i]
    return out
