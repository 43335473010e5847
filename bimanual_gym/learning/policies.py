"""The two behaviour-cloning learners and the policies they give.

* :class:`MlpLearner` (``mlp``), ours: an MLP over the last ``history`` observations
  (normalised per channel; one by default, without velocities: see ``data.input_columns``),
  regressing the learned label columns (normalised), mean-squared error, AdamW.
* :class:`ActLearner` (``act``): LeRobot's own ACT (``lerobot.policies``), state-based, built
  through lerobot's policy factory (``make_policy_config`` / ``make_policy`` /
  ``make_pre_post_processors``) and trained with its optimiser preset
  (``config.get_optimizer_preset()``, AdamW, gradient clipping at its ``grad_clip_norm``) on
  batches laid out as lerobot's training loop feeds it (normalised by its processor, action
  chunks with ``action_is_pad``). ACT needs an environment state or an image besides the
  robot state: ``observation.state`` is split into the arms' channels (``left/...``,
  ``right/...``: ``observation.state``) and the rest (interface, task:
  ``observation.environment_state``, as lerobot's PushT keypoints are).

A policy (:class:`MlpPolicy`, :class:`ActPolicy`) maps one observation of the env (float64,
``observation.state``'s channels) to one full label row (every column, the constant ones
filled in), has ``reset()``, and is saved to / loaded from a folder (:func:`load_policy`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.learning.data import (
    Demonstrations,
    LabelSpace,
    columns_in,
    input_columns,
    mean_std,
)

META_FILE = "bc_policy.json"
EXTRA = "lerobot"


@dataclass(frozen=True)
class MlpConfig:
    """Our baseline: an MLP over a short observation history."""

    history: int = 1  # frames seen, the current one included (more: data.input_columns)
    velocities: bool = False  # see the velocity channels (data.input_columns)
    hidden: int = 256
    layers: int = 3
    lr: float = 1e-3
    weight_decay: float = 1e-4
    batch_size: int = 256
    obs_noise: float = 0.05  # std of Gaussian noise on the normalised inputs in training
    # Also see the time since the episode began [s / longest demonstration]: the plan's phase,
    # which a state at rest does not tell (the operator waits at the start, then moves).
    clock: bool = False

    def __post_init__(self) -> None:
        for name in ("history", "hidden", "layers", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"MlpConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not (self.lr > 0 and self.weight_decay >= 0 and self.obs_noise >= 0):
            raise ValueError("MlpConfig: lr must be > 0, weight_decay and obs_noise >= 0")


@dataclass(frozen=True)
class ActConfig:
    """LeRobot's ACT, sized for a CPU: lerobot's defaults are dim_model 512, 4 encoder layers,
    chunks of 100 (2 s here) and lr 1e-5 (for ~100k steps on a GPU)."""

    chunk_size: int = 20  # 0.4 s at 50 Hz
    n_action_steps: int = 10  # replanned every 0.2 s
    dim_model: int = 128
    dim_feedforward: int = 512
    n_heads: int = 4
    n_encoder_layers: int = 2
    n_decoder_layers: int = 1
    use_vae: bool = True
    latent_dim: int = 32
    lr: float = 1e-4  # into ACTConfig.optimizer_lr, which its preset reads
    batch_size: int = 64
    velocities: bool = False  # see the velocity channels (data.input_columns)

    def __post_init__(self) -> None:
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError("ActConfig: need 1 <= n_action_steps <= chunk_size")
        if not (self.lr > 0 and self.batch_size >= 1):
            raise ValueError("ActConfig: lr must be > 0 and batch_size >= 1")


POLICY_CONFIGS = {"mlp": MlpConfig, "act": ActConfig}


def _meta(kind: str, config: Any, demos: Demonstrations, labels: LabelSpace, obs_stats) -> dict:
    """What a checkpoint says besides its weights; ``observation_*`` are of the policy's input
    columns (``input_columns``) of the env's observation."""
    return {
        "kind": kind,
        "config": asdict(config),
        "target": demos.target,
        "labels": labels.to_dict(),
        "observation_names": list(demos.observation_names),
        "input_columns": input_columns(demos, config.velocities).tolist(),
        "observation_mean": obs_stats[0].tolist(),
        "observation_std": obs_stats[1].tolist(),
        "env": demos.env_spec,
        "dataset": str(demos.root),
        "episodes": demos.episodes,
        "max_demo_steps": int(np.max(demos.episode_end - demos.episode_start)),
    }


def _clock_scale(demos: Demonstrations) -> float:
    """Steps of the longest demonstration: the clock input is steps since reset over it."""
    return float(np.max(demos.episode_end - demos.episode_start))


def _mlp(torch, n_in: int, n_out: int, config: MlpConfig):
    layers, width = [], n_in
    for _ in range(config.layers):
        layers += [torch.nn.Linear(width, config.hidden), torch.nn.GELU()]
        width = config.hidden
    layers.append(torch.nn.Linear(width, n_out))
    return torch.nn.Sequential(*layers)


class MlpLearner:
    """Trains :class:`MlpPolicy` on demonstrations (module docstring)."""

    kind = "mlp"

    def __init__(self, demos: Demonstrations, labels: LabelSpace, config: MlpConfig, seed: int):
        torch = self.torch = require("torch", "rl")
        torch.manual_seed(seed)
        self.demos, self.labels, self.config = demos, labels, config
        obs = demos.observation[:, input_columns(demos, config.velocities)]
        self.obs_stats = mean_std(obs)
        y = demos.label[:, labels.learned].astype(np.float64)
        self.label_stats = mean_std(y)
        self.x = torch.as_tensor((obs - self.obs_stats[0]) / self.obs_stats[1]).float()
        self.y = torch.as_tensor((y - self.label_stats[0]) / self.label_stats[1]).float()
        n_in = config.history * obs.shape[1] + config.clock
        steps = np.arange(len(obs)) - demos.episode_start
        self.clock = torch.as_tensor(steps / _clock_scale(demos), dtype=torch.float32)[:, None]
        self.model = _mlp(torch, n_in, len(labels.learned), config)
        self.optimizer = torch.optim.AdamW(
            self.model.parameters(), lr=config.lr, weight_decay=config.weight_decay
        )

    def train_step(self, rng: np.random.Generator) -> float:
        torch, config = self.torch, self.config
        rows = rng.integers(0, len(self.x), config.batch_size)
        window = torch.as_tensor(self.demos.history_rows(rows, config.history))
        x = self.x[window].reshape(len(rows), -1)
        if config.obs_noise:
            x = x + config.obs_noise * torch.randn_like(x)
        if config.clock:
            x = torch.cat([x, self.clock[torch.as_tensor(rows)]], dim=1)
        self.model.train()
        loss = torch.nn.functional.mse_loss(self.model(x), self.y[torch.as_tensor(rows)])
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return loss.item()

    def meta(self) -> dict:
        m = _meta(self.kind, self.config, self.demos, self.labels, self.obs_stats)
        m["label_mean"], m["label_std"] = (s.tolist() for s in self.label_stats)
        m["clock_scale"] = _clock_scale(self.demos)
        return m

    def save(self, directory: Path) -> Path:
        directory.mkdir(parents=True, exist_ok=True)
        self.torch.save(self.model.state_dict(), directory / "model.pt")
        (directory / META_FILE).write_text(json.dumps(self.meta(), indent=1))
        return directory

    def policy(self) -> MlpPolicy:
        return MlpPolicy(self.meta(), self.model)


class MlpPolicy:
    """An MLP's policy: observation (float64) → full label row."""

    def __init__(self, meta: dict, model: Any) -> None:
        self.torch = require("torch", "rl")
        self.meta, self.model = meta, model
        self.config = MlpConfig(**meta["config"])
        self.labels = LabelSpace.from_dict(meta["labels"])
        self.bind(None)
        self._mean = np.asarray(meta["observation_mean"])
        self._std = np.asarray(meta["observation_std"])
        self._label_mean = np.asarray(meta["label_mean"])
        self._label_std = np.asarray(meta["label_std"])
        self._window: list[np.ndarray] = []
        self._steps = 0

    def bind(self, observation_names: Sequence[str] | None) -> None:
        """Read the env's observation ``observation_names`` by name (``data.columns_in``)."""
        self._inputs = columns_in(self.meta, "input_columns", observation_names)

    @classmethod
    def load(cls, directory: Path, meta: dict) -> MlpPolicy:
        torch = require("torch", "rl")
        config = MlpConfig(**meta["config"])
        n_in = config.history * len(meta["input_columns"]) + config.clock
        model = _mlp(torch, n_in, len(meta["labels"]["learned"]), config)
        model.load_state_dict(torch.load(directory / "model.pt", weights_only=True))
        return cls(meta, model)

    def reset(self) -> None:
        self._window = []
        self._steps = 0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        # float32 first: what the dataset stored and the model was fitted on
        x = (np.asarray(observation, dtype=np.float32)[self._inputs] - self._mean) / self._std
        if not self._window:
            self._window = [x] * self.config.history
        self._window = [*self._window[1:], x]
        self.model.eval()
        with self.torch.no_grad():
            clock = [self._steps / self.meta["clock_scale"]] if self.config.clock else []
            inp = self.torch.as_tensor(
                np.concatenate([*self._window, clock]), dtype=self.torch.float32
            )
            out = self.model(inp[None])[0].double().numpy()
        self._steps += 1
        return self.labels.full(out * self._label_std + self._label_mean)


def _act_split(names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Columns of the robot state (the arms' channels) and of the environment state (rest)."""
    arm = np.array([n.startswith(("left/", "right/")) for n in names])
    return np.flatnonzero(arm), np.flatnonzero(~arm)


def _act_modules():
    require("lerobot", EXTRA)
    from lerobot.configs.types import NormalizationMode
    from lerobot.policies.factory import (
        get_policy_class,
        make_policy,
        make_policy_config,
        make_pre_post_processors,
    )

    return SimpleNamespace(
        NormalizationMode=NormalizationMode,
        get_policy_class=get_policy_class,
        make_policy=make_policy,
        make_policy_config=make_policy_config,
        make_pre_post_processors=make_pre_post_processors,
    )


class ActLearner:
    """Trains LeRobot's ACT (module docstring)."""

    kind = "act"

    def __init__(self, demos: Demonstrations, labels: LabelSpace, config: ActConfig, seed: int):
        torch = self.torch = require("torch", EXTRA)
        lr = _act_modules()
        torch.manual_seed(seed)
        self.demos, self.labels, self.config = demos, labels, config
        inputs = input_columns(demos, config.velocities)
        names = tuple(demos.observation_names[i] for i in inputs)
        self.obs_stats = mean_std(demos.observation[:, inputs])
        state, env = _act_split(names)  # positions among the inputs
        self.state_cols, self.env_cols = inputs[state], inputs[env]  # in the observation
        y = demos.label[:, labels.learned]
        y_mean, y_std = mean_std(y)
        names = demos.observation_names

        def feature(cols: np.ndarray, all_names) -> dict:
            return {
                "dtype": "float32",
                "shape": (len(cols),),
                "names": [all_names[i] for i in cols],
            }

        features = {
            "observation.state": feature(self.state_cols, names),
            "observation.environment_state": feature(self.env_cols, names),
            "action": feature(labels.learned, labels.names),
        }

        def stats(mean, std) -> dict:
            return {
                "mean": torch.as_tensor(mean, dtype=torch.float32),
                "std": torch.as_tensor(std, dtype=torch.float32),
            }

        m, s = self.obs_stats
        self.stats = {
            "observation.state": stats(m[state], s[state]),
            "observation.environment_state": stats(m[env], s[env]),
            "action": stats(y_mean, y_std),
        }
        mode = lr.NormalizationMode
        cfg = lr.make_policy_config(
            "act",
            device="cpu",
            push_to_hub=False,
            chunk_size=config.chunk_size,
            n_action_steps=config.n_action_steps,
            dim_model=config.dim_model,
            dim_feedforward=config.dim_feedforward,
            n_heads=config.n_heads,
            n_encoder_layers=config.n_encoder_layers,
            n_decoder_layers=config.n_decoder_layers,
            use_vae=config.use_vae,
            latent_dim=config.latent_dim,
            optimizer_lr=config.lr,
            pretrained_backbone_weights=None,  # no images: no backbone downloaded
            normalization_mapping={
                "VISUAL": mode.IDENTITY,
                "STATE": mode.MEAN_STD,
                "ENV": mode.MEAN_STD,
                "ACTION": mode.MEAN_STD,
            },
        )
        # lerobot's factory takes the features and statistics from dataset metadata: ours,
        # with the observation split and the label as "action".
        self.policy_model = lr.make_policy(
            cfg, ds_meta=SimpleNamespace(features=features, stats=self.stats)
        )
        self.preprocessor, self.postprocessor = lr.make_pre_post_processors(
            cfg, dataset_stats=self.stats
        )
        preset = cfg.get_optimizer_preset()
        self.grad_clip_norm = preset.grad_clip_norm
        self.optimizer = preset.build(self.policy_model.get_optim_params())
        self.obs = torch.as_tensor(demos.observation)
        self.y = torch.as_tensor(y)

    def train_step(self, rng: np.random.Generator) -> float:
        torch, config = self.torch, self.config
        rows = rng.integers(0, len(self.obs), config.batch_size)
        chunk, pad = self.demos.chunk_rows(rows, config.chunk_size)
        obs = self.obs[torch.as_tensor(rows)]
        batch = {
            "observation.state": obs[:, torch.as_tensor(self.state_cols)],
            "observation.environment_state": obs[:, torch.as_tensor(self.env_cols)],
            "action": self.y[torch.as_tensor(chunk)],
            "action_is_pad": torch.as_tensor(pad),
        }
        batch = self.preprocessor(batch)
        self.policy_model.train()
        loss, _ = self.policy_model.forward(batch)
        self.optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy_model.parameters(), self.grad_clip_norm)
        self.optimizer.step()
        return loss.item()

    def meta(self) -> dict:
        m = _meta(self.kind, self.config, self.demos, self.labels, self.obs_stats)
        m["state_columns"], m["env_columns"] = self.state_cols.tolist(), self.env_cols.tolist()
        return m

    def save(self, directory: Path) -> Path:
        directory.mkdir(parents=True, exist_ok=True)
        self.policy_model.save_pretrained(directory)
        self.preprocessor.save_pretrained(directory)
        self.postprocessor.save_pretrained(directory)
        (directory / META_FILE).write_text(json.dumps(self.meta(), indent=1))
        return directory

    def policy(self) -> ActPolicy:
        return ActPolicy(self.meta(), self.policy_model, self.preprocessor, self.postprocessor)


class ActPolicy:
    """LeRobot's ACT as a policy: its ``select_action`` (action queue of ``n_action_steps``)
    between its pre- and post-processor."""

    def __init__(self, meta: dict, model: Any, preprocessor: Any, postprocessor: Any) -> None:
        self.torch = require("torch", EXTRA)
        self.meta, self.model = meta, model
        self.preprocessor, self.postprocessor = preprocessor, postprocessor
        self.labels = LabelSpace.from_dict(meta["labels"])
        self.bind(None)

    def bind(self, observation_names: Sequence[str] | None) -> None:
        """Read the env's observation ``observation_names`` by name (``data.columns_in``)."""
        self._state = columns_in(self.meta, "state_columns", observation_names)
        self._env = columns_in(self.meta, "env_columns", observation_names)

    @classmethod
    def load(cls, directory: Path, meta: dict) -> ActPolicy:
        lr = _act_modules()
        model = lr.get_policy_class("act").from_pretrained(directory)
        pre, post = lr.make_pre_post_processors(model.config, pretrained_path=str(directory))
        return cls(meta, model, pre, post)

    def reset(self) -> None:
        self.model.reset()

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        torch = self.torch
        obs = np.asarray(observation, dtype=np.float32)
        batch = {
            "observation.state": torch.as_tensor(obs[self._state]),
            "observation.environment_state": torch.as_tensor(obs[self._env]),
        }
        with torch.no_grad():
            action = self.postprocessor(self.model.select_action(self.preprocessor(batch)))
        return self.labels.full(action.reshape(-1).double().numpy())


LEARNERS = {"mlp": MlpLearner, "act": ActLearner}


def load_policy(directory: str | Path) -> MlpPolicy | ActPolicy:
    """A saved policy (a checkpoint folder written by a learner's ``save``)."""
    directory = Path(directory)
    path = directory / META_FILE
    if not path.exists():
        raise FileNotFoundError(f"{directory} is not a bimanual_gym BC checkpoint (no {META_FILE})")
    meta = json.loads(path.read_text())
    loaders = {"mlp": MlpPolicy.load, "act": ActPolicy.load}
    if meta["kind"] not in loaders:
        raise ValueError(f"unknown policy kind {meta['kind']!r}; kinds: {', '.join(loaders)}")
    return loaders[meta["kind"]](directory, meta)
