"""The one env class: a task, its robots and their controller, an operator interface, composed.

Data flow of one step (docs/architecture.md):

    action (operator channels) → interface.decode → operator state per arm
      → autonomy chain (first layer: the interface's direct mapping, e.g. IndependentDualArm,
        000 eq. 4-7; shared-autonomy wrappers add layers) → references per arm
      → controller.command (the task's robots pick it: Cartesian impedance, 000 eq. 8, on the
        Pandas; 003's kinematic PID on Baxter), then native MuJoCo every 1 kHz physics step
      → mj_step x substeps (:func:`substep_counts`) → observation, reward terms, success, metrics
      → interface.feedback (what the operator's devices should render), shaped by the layers
        that render feedback (haptic assistance) → the observation's feedback channels
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import mujoco
import numpy as np

from bimanual_gym.autonomy import AutonomyLayer
from bimanual_gym.channels import ChannelLayout
from bimanual_gym.control.references import Controller
from bimanual_gym.envs.scene import build_scene
from bimanual_gym.interface.operator_command import ArmCommand, Control
from bimanual_gym.rendering import RenderQuality, make_renderer
from bimanual_gym.robots.ik import solve_ik
from bimanual_gym.robots.parts import PartKind, RobotPart

HandPoses = dict[str, tuple[np.ndarray, np.ndarray]]


class Interface(Protocol):
    """A model of the human interface: operator channels → operator state per arm, and back
    (the forces its devices render)."""

    layout: ChannelLayout  # the action: the operator's channels
    sides: tuple[str, ...]
    sample_period_s: float
    state_layout: ChannelLayout  # the decoded operator state, as observation channels
    feedback_layout: ChannelLayout  # what the devices render (empty: no feedback)

    def reset(self, home_hand_poses: HandPoses) -> None: ...

    def action_for(self, hand_poses: HandPoses) -> np.ndarray: ...

    def task_controls(self, side: str) -> tuple[Control, ...]:
        """What an arm commands besides its pose (gesture, stiffness, buttons)."""
        ...

    def operator_command(self, env: TeleopEnv) -> dict[str, ArmCommand]:
        """The decoded state after the last step as task-space commands per arm."""
        ...

    def channels_for(self, env: TeleopEnv, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The channels of a perfect operator meaning ``commands``: decoding them gives back
        the commands (the interface's round trip, ``tests/test_task_space.py``)."""
        ...

    def decode(self, action: np.ndarray) -> tuple[dict[str, Any], tuple[str, ...]]: ...

    def default_autonomy(self) -> AutonomyLayer:
        """The first layer of the autonomy chain: the direct mapping of this interface."""
        ...

    def state_vector(self, state: dict[str, Any] | None) -> np.ndarray:
        """The operator state as ``state_layout`` numbers (None: before the first step)."""
        ...

    def feedback(self, env: TeleopEnv) -> np.ndarray:
        """After the physics step: the feedback its devices would render (``feedback_layout``)."""
        ...


class Robots(Protocol):
    """The robots of a task, as named parts: how they enter the scene and which controller
    drives them (built from the parts)."""

    parts: tuple[RobotPart, ...]  # observation order: the parts' layouts, in this order
    floor_z: float  # [m], below the world frame: where the robots' stands end

    def new_spec(self) -> mujoco.MjSpec:
        """The spec a scene starts from: empty, or a robot file that names its own parts."""
        ...

    def build(self, spec: mujoco.MjSpec) -> None:
        """Attach the robots and their controller's actuators to the scene."""

    def controller(self, model: mujoco.MjModel, config: Any, period_s: float) -> Controller:
        """The controller of the parts, commanded every ``period_s`` (the operator period)."""
        ...


class Task(Protocol):
    """A task: its robots and props, start state, observation, reward terms, success, metrics."""

    name: str
    robots: Robots
    time_limit_s: float
    observation_layout: ChannelLayout
    home_hand_poses: HandPoses
    # Start joint positions per part, or None: then every arm's are solved by IK for
    # ``home_hand_poses`` (parts left out start at the model's qpos0).
    home_joint_positions: dict[str, np.ndarray] | None

    def build(self, spec: mujoco.MjSpec) -> None: ...

    def bind(self, model: mujoco.MjModel) -> None: ...

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator): ...

    def observe(self, data: mujoco.MjData) -> np.ndarray: ...

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: dict[str, Any]
    ) -> TaskStep:
        """After the physics step; ``operator``: the decoded operator state of this step."""
        ...

    def metrics(self) -> dict[str, float]: ...


class TaskStep(Protocol):
    reward_terms: dict[str, float]
    success: bool
    failure: str | None


def substep_counts(period_s: float, timestep_s: float) -> tuple[int, ...]:
    """Physics steps per operator step, one cycle of them (docs/architecture.md, "Rates").

    The operator period T comes from the interface and need not be a whole number of physics
    steps dt (001's Kinect at 30 Hz: 33.3 ms). Operator step k (from 0 at reset) then gets
    ``round((k+1) T/dt) - round(k T/dt)`` substeps (round half up): 33, 34, 33 for 30 Hz at
    1 ms, so after any step the physics time is within dt/2 of k T, the stream is not
    resampled, and the pattern is a fixed function of k (deterministic). Returned: one cycle,
    repeated from k = 0 (a single count where T is a whole number of steps).
    """
    ratio = period_s / timestep_s
    if not (np.isfinite(ratio) and ratio >= 1.0 - 1e-9):
        raise ValueError(
            f"the operator period ({period_s} s) must be at least one physics step ({timestep_s} s)"
        )
    whole = round(ratio)
    if np.isclose(ratio, whole, rtol=0.0, atol=1e-9):
        return (int(whole),)
    # The cycle: the smallest q with q T/dt within 1e-9 of a whole number (3 for 30 Hz).
    for cycle in range(2, 1001):
        if abs(cycle * ratio - round(cycle * ratio)) < 1e-6:
            break
    else:
        raise ValueError(f"the operator period {period_s} s has no cycle of physics steps")
    return tuple(
        int(np.floor((k + 1) * ratio + 0.5) - np.floor(k * ratio + 0.5)) for k in range(cycle)
    )


def robot_observation_layout(parts: tuple[RobotPart, ...]) -> ChannelLayout:
    """The robots' part of the observation: each part's layout, in the parts' order."""
    return ChannelLayout(g for part in parts for g in part.observation_layout().groups)


class TeleopEnv(gym.Env):
    """Bimanual teleoperation: the action is the operator's raw channels (see ``action_names``)."""

    # render_fps is replaced per instance by the interface's rate (1 / dt).
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        task: Task,
        interface: Interface,
        controller: Any = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        camera: str = "overview",
        render_quality: RenderQuality | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}"
            )
        self.task = task
        self.interface = interface
        self.render_mode = render_mode
        robots = task.robots
        self.model = build_scene(robots, task.build, task.name)
        self.data = mujoco.MjData(self.model)
        # Rates from one place: the operator period is the interface's; the physics steps per
        # operator step follow from it (substep_counts: whole, or varying 33/34/33).
        self.dt = interface.sample_period_s
        self._substep_cycle = substep_counts(self.dt, self.model.opt.timestep)
        self.substeps = self._substep_cycle[0]  # of the last step (the next, before any)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        # The task's time limit truncates the episode here, not a registration default, so a
        # task config's ``time_limit_s`` holds (gym.make's max_episode_steps may cut it shorter).
        self.max_episode_steps = max(1, round(task.time_limit_s / self.dt))
        self._elapsed_steps = 0
        task.bind(self.model)
        self.robot_parts: tuple[RobotPart, ...] = tuple(robots.parts)
        self.sides = tuple(p.name for p in self.robot_parts if p.kind is PartKind.ARM)
        self.controller = robots.controller(self.model, controller, self.dt)
        self.arms = self.controller.arms  # ids per arm part
        self._part_qpos = {
            p.name: self.model.jnt_qposadr[[self.model.joint(j).id for j in p.joints]]
            for p in self.robot_parts
        }
        if task.home_joint_positions is None:
            self._home_q = self._solve_home()
        else:
            self._home_q = {
                s: np.array(q, dtype=float) for s, q in task.home_joint_positions.items()
            }
        unknown = [name for name in self._home_q if name not in self._part_qpos]
        if unknown:
            raise KeyError(f"home joint positions for {unknown}; parts: {tuple(self._part_qpos)}")

        obs_layout = ChannelLayout(
            g
            for layout in (
                robot_observation_layout(self.robot_parts),
                interface.state_layout,
                interface.feedback_layout,
                task.observation_layout,
            )
            for g in layout.groups
        )
        self.observation_layout = obs_layout
        self.observation_names = obs_layout.names
        self.action_names = interface.layout.names
        self.observation_space = obs_layout.space()
        self._init_observation()
        self.action_space = interface.layout.space()

        self.autonomy: list[AutonomyLayer] = []
        self.install_autonomy(interface.default_autonomy())
        self._operator: dict[str, Any] = {}
        self._targets: dict[str, Any] = {}
        self._feedback = np.zeros(interface.feedback_layout.size)
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._render_size = (height, width)
        self.camera = camera  # what render() shows
        # What the rgb_array renderer draws (rendering.RenderQuality; None: by frame size), read
        # when the renderer is created, on the first render().
        self.render_quality = render_quality
        self._instability_warnings = [  # live views of MuJoCo's counters
            self.data.warning[w]
            for w in (
                mujoco.mjtWarning.mjWARN_BADQPOS,
                mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC,
            )
        ]

    # -- construction helpers -------------------------------------------------------------
    def _solve_home(self) -> dict[str, np.ndarray]:
        """Joint positions putting each end effector at the task's home hand pose."""
        scratch = mujoco.MjData(self.model)
        home = {}
        postures = {p.name: p.posture for p in self.robot_parts}
        for side, ids in self.arms.items():
            pos, quat_wxyz = self.task.home_hand_poses[side]
            q, residual = solve_ik(
                self.model,
                scratch,
                ids.site_id,
                ids.qpos_ids,
                ids.dof_ids,
                pos,
                quat_wxyz,
                np.asarray(postures[side]),
            )
            if residual > 1e-4:
                raise RuntimeError(f"{side} home pose unreachable (IK residual {residual:.2e})")
            home[side] = q
        return home

    def home_action(self) -> np.ndarray:
        """The channels of a relaxed operator holding both hands at the task's home pose."""
        return self.interface.action_for(self.task.home_hand_poses)

    def install_autonomy(self, layer: AutonomyLayer) -> None:
        """Append a layer to the autonomy chain (what shared-autonomy wrappers call); a layer
        that ``drives`` arms in place of the operator is announced to the task
        (:mod:`bimanual_gym.autonomy`)."""
        self.autonomy.append(layer)
        drives = tuple(getattr(layer, "drives", ()))
        if drives and hasattr(self.task, "policy_drives"):
            self.task.policy_drives(drives)

    # -- gym API ----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        for name, q in self._home_q.items():
            data.qpos[self._part_qpos[name]] = q
        self.task.reset(model, data, self.np_random)
        mujoco.mj_kinematics(model, data)
        # Holding the start posture is an equilibrium of every controller (the Cartesian
        # impedance's null-space posture is the start posture too).
        self.controller.reset(data)
        mujoco.mj_forward(model, data)
        self.interface.reset(self.task.home_hand_poses)
        for layer in self.autonomy:
            layer.reset()
        self._operator = {}
        self._targets = {}
        self._elapsed_steps = 0
        self._feedback = self._render_feedback()
        return self._observe(), self._info(None, (), False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        operator, faults = self.interface.decode(action)
        targets: dict[str, Any] = {}
        for layer in self.autonomy:
            targets = layer(operator, targets)
        self.controller.command(self.data, targets)
        self._operator, self._targets = operator, targets

        unstable_before = sum(w.number for w in self._instability_warnings)
        cycle = self._substep_cycle
        self.substeps = cycle[self._elapsed_steps % len(cycle)]
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        # MuJoCo resets a diverging simulation itself and counts the event.
        diverged = sum(w.number for w in self._instability_warnings) > unstable_before
        # mj_step leaves body and site poses at the state before its last integration; bring
        # them to the current qpos so every pose in the observation is of the same instant.
        # (Contact and force sensors stay those of the last 1 ms physics step.)
        mujoco.mj_kinematics(self.model, self.data)

        outcome = self.task.evaluate(self.model, self.data, operator)
        self._feedback = self._render_feedback()
        reward = float(sum(outcome.reward_terms.values()))
        terminated = bool(outcome.success or outcome.failure is not None or diverged)
        self._elapsed_steps += 1
        truncated = self._elapsed_steps >= self.max_episode_steps  # as gymnasium's TimeLimit
        info = self._info(outcome, faults, diverged)
        if self.render_mode == "human":
            self.render()
        return self._observe(), reward, terminated, truncated, info

    def _render_feedback(self) -> np.ndarray:
        """The interface's feedback after the layers that shape it (e.g. haptic assistance,
        which renders it; without such a layer the devices render nothing)."""
        if not self.interface.feedback_layout.size:
            return self._feedback
        raw = self.interface.feedback(self)
        rendered = np.zeros_like(raw)
        for layer in self.autonomy:
            shape = getattr(layer, "render_feedback", None)
            if shape is not None:
                rendered = shape(raw, rendered)
        return rendered

    @property
    def feedback(self) -> np.ndarray:
        """What the operator's devices render now (``interface.feedback_layout``)."""
        return self._feedback

    def _info(self, outcome: TaskStep | None, faults: tuple[str, ...], diverged: bool) -> dict:
        return {
            "is_success": bool(outcome is not None and outcome.success),
            "failure": None if outcome is None else outcome.failure,
            "reward_terms": {} if outcome is None else dict(outcome.reward_terms),
            "metrics": self.task.metrics(),
            "sensor_faults": faults,
            "diverged": diverged,
        }

    @property
    def operator_state(self) -> dict[str, Any]:
        """The operator state decoded at the last step, per arm (empty right after reset)."""
        return self._operator

    @property
    def arm_targets(self) -> dict[str, Any]:
        """The references sent to the arms at the last step, after every autonomy layer."""
        return self._targets

    def _init_observation(self) -> None:
        """Gather/scatter indices so one observation costs a handful of numpy calls: every
        part's channels are copies of qpos, qvel, site positions, body orientations or sensor
        data, gathered per source and scattered to their places in the layout."""
        model, layout = self.model, self.observation_layout
        sources: dict[str, list[int]] = {k: [] for k in ("qpos", "qvel", "site", "body", "sensor")}
        targets: dict[str, list[int]] = {k: [] for k in sources}

        def put(source: str, ids, name: str) -> None:
            sources[source] += [int(i) for i in np.atleast_1d(ids)]
            targets[source] += list(np.r_[layout.slice(name)])

        for part in self.robot_parts:
            qpos, qvel = self._part_qpos[part.name], self._part_dofs(part)
            s = part.name
            if part.kind is PartKind.BASE:
                put("qpos", qpos, f"{s}/pose")
                put("qvel", qvel, f"{s}/velocity")
                continue
            put("qpos", qpos, f"{s}/q")
            put("qvel", qvel, f"{s}/qd")
            if part.kind is not PartKind.ARM:
                continue
            site = model.site(part.ee_site).id
            if not np.allclose(model.site_quat[site], (1.0, 0.0, 0.0, 0.0)):
                raise ValueError(f"{s} end-effector site must be aligned with its body")
            sources["site"] += [site] * 3
            targets["site"] += list(np.r_[layout.slice(f"{s}/ee_pos")])
            sources["body"] += [int(model.site_bodyid[site])] * 4
            targets["body"] += list(np.r_[layout.slice(f"{s}/ee_quat")])
            names = ("ft_force", "ft_torque", "pad_normal_force")
            for sensor, name in zip(
                (part.ft_force_sensor, part.ft_torque_sensor, part.touch_sensor), names, strict=True
            ):
                if sensor is not None:
                    adr, dim = model.sensor(sensor).adr[0], model.sensor(sensor).dim[0]
                    put("sensor", np.arange(adr, adr + dim), f"{s}/{name}")
        self._obs_qpos = np.array(sources["qpos"], dtype=int)
        self._obs_qvel = np.array(sources["qvel"], dtype=int)
        # Sites and bodies: one id per part, positions (3) and quaternions (4) raveled.
        self._obs_sites = np.array(sources["site"][::3], dtype=int)
        self._obs_bodies = np.array(sources["body"][::4], dtype=int)
        self._obs_sensordata = np.array(sources["sensor"], dtype=int)
        # Where the gathered values (grouped by source) go in the layout.
        self._obs_robot_idx = np.array(
            [i for key in ("qpos", "qvel", "site", "body", "sensor") for i in targets[key]],
            dtype=int,
        )
        start = layout.size - (
            self.interface.state_layout.size
            + self.interface.feedback_layout.size
            + self.task.observation_layout.size
        )
        n_state = self.interface.state_layout.size
        self._obs_operator = slice(start, start + n_state)
        self._obs_feedback = slice(
            start + n_state, start + n_state + self.interface.feedback_layout.size
        )
        self._obs_task = slice(layout.size - self.task.observation_layout.size, layout.size)

    def _part_dofs(self, part: RobotPart) -> np.ndarray:
        return self.model.jnt_dofadr[[self.model.joint(j).id for j in part.joints]]

    def _observe(self) -> np.ndarray:
        data = self.data
        obs = np.empty(self.observation_layout.size)
        obs[self._obs_robot_idx] = np.concatenate(
            (
                data.qpos[self._obs_qpos],
                data.qvel[self._obs_qvel],
                data.site_xpos[self._obs_sites].ravel(),
                data.xquat[self._obs_bodies].ravel(),
                data.sensordata[self._obs_sensordata],
            )
        )
        obs[self._obs_operator] = self.interface.state_vector(self._operator or None)
        obs[self._obs_feedback] = self._feedback
        obs[self._obs_task] = self.task.observe(data)
        if not np.isfinite(obs).all():  # only after a divergence MuJoCo could not reset
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return obs

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=... to make")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer  # needs a display; imported only when asked for

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        renderer = self.renderer
        renderer.update_scene(self.data, camera=self.camera)
        return renderer.render()

    @property
    def renderer(self) -> mujoco.Renderer:
        """The ``rgb_array`` renderer, created on first use (``bimanual_gym.rendering``: the
        OpenGL backend, and below 640 x 480 no shadows, reflections or multisampling unless
        ``render_quality`` asks; its scene flags can be changed with MuJoCo's own API,
        ``env.unwrapped.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = True``)."""
        if self._renderer is None:
            height, width = self._render_size
            self._renderer = make_renderer(self.model, height, width, self.render_quality)
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
