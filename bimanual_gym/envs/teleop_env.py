"""The one env class: a task, its robots and their controller, an operator interface, composed.

Data flow of one step (docs/architecture.md):

    action (operator channels) → interface.decode → operator state per arm
      → autonomy chain (first layer: the interface's direct mapping, e.g. IndependentDualArm,
        000 eq. 4-7; shared-autonomy wrappers add layers) → references per arm
      → controller.command (the task's robots pick it: Cartesian impedance, 000 eq. 8, on the
        Pandas; 003's kinematic PID on Baxter), then native MuJoCo every 1 kHz physics step
      → mj_step x substeps → observation, reward terms, success, metrics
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
from bimanual_gym.channels import ChannelLayout, quat, scalar, values, vec3
from bimanual_gym.control.impedance import ArmHandles
from bimanual_gym.envs.scene import build_scene
from bimanual_gym.interface.operator_command import ArmCommand, Control
from bimanual_gym.rendering import RenderQuality, make_renderer
from bimanual_gym.robots.ik import solve_ik
from bimanual_gym.robots.panda import ArmModel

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


class Controller(Protocol):
    """Drives the arms from references; built by the task's robots."""

    arms: dict[str, ArmHandles]

    def reset(self, data: mujoco.MjData) -> None:
        """Hold the arms where ``data`` has them (kinematics are up to date)."""

    def command(self, data: mujoco.MjData, references: dict[str, Any]) -> None: ...

    def reference_names(self, side: str) -> tuple[str, ...]: ...

    def reference_row(self, side: str, reference: Any) -> list[float]: ...


class Robots(Protocol):
    """The robots of a task: how they enter the scene and which controller drives them."""

    arm: ArmModel  # per-arm names (before the side prefix)
    sides: tuple[str, ...]
    floor_z: float  # [m], below the world frame: where the robots' stands end

    def new_spec(self) -> mujoco.MjSpec:
        """The spec a scene starts from: empty, or a robot file that names its own parts."""
        ...

    def build(self, spec: mujoco.MjSpec) -> None:
        """Attach the robots and their controller's actuators to the scene."""

    def controller(self, model: mujoco.MjModel, config: Any) -> Controller: ...


class Task(Protocol):
    """A task: its robots and props, start state, observation, reward terms, success, metrics."""

    name: str
    robots: Robots
    time_limit_s: float
    observation_layout: ChannelLayout
    home_hand_poses: HandPoses
    # Start joint positions per arm, or None: then solved by IK for ``home_hand_poses``.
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


def arm_observation_layout(arm: ArmModel, side: str) -> ChannelLayout:
    n = arm.n_joints
    groups = [
        values(f"{side}/q", n, unit="rad"),
        values(f"{side}/qd", n, unit="rad/s"),
        vec3(f"{side}/ee_pos", unit="m (world)"),
        quat(f"{side}/ee_quat"),
        vec3(f"{side}/ft_force", unit="N (flange frame)"),
        vec3(f"{side}/ft_torque", unit="N m (flange frame)"),
    ]
    if arm.touch_sensor is not None:
        groups.append(scalar(f"{side}/pad_normal_force", 0.0, unit="N"))
    return ChannelLayout(groups)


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
        self.dt = interface.sample_period_s
        self.substeps = round(self.dt / self.model.opt.timestep)
        if not np.isclose(self.substeps * self.model.opt.timestep, self.dt):
            raise ValueError("the operator period must be a multiple of the physics timestep")
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        # The task's time limit truncates the episode here, not a registration default, so a
        # task config's ``time_limit_s`` holds (gym.make's max_episode_steps may cut it shorter).
        self.max_episode_steps = max(1, round(task.time_limit_s / self.dt))
        self._elapsed_steps = 0
        task.bind(self.model)
        self.sides = robots.sides
        arm = robots.arm
        self.controller = robots.controller(self.model, controller)
        self.arms = self.controller.arms  # ids per side
        sensors = [arm.ft_force_sensor, arm.ft_torque_sensor]
        if arm.touch_sensor is not None:
            sensors.append(arm.touch_sensor)
        self._sensor_slices = {
            side: [self._sensor_slice(f"{side}/{name}") for name in sensors] for side in self.sides
        }
        if task.home_joint_positions is None:
            self._home_q = self._solve_home()
        else:
            self._home_q = {
                s: np.array(q, dtype=float) for s, q in task.home_joint_positions.items()
            }

        arm_layouts = [arm_observation_layout(arm, side) for side in self.sides]
        obs_layout = ChannelLayout(
            g
            for layout in (
                *arm_layouts,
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
    def _sensor_slice(self, name: str) -> slice:
        sensor = self.model.sensor(name)
        return slice(sensor.adr[0], sensor.adr[0] + sensor.dim[0])

    def _solve_home(self) -> dict[str, np.ndarray]:
        """Joint positions putting each end effector at the task's home hand pose."""
        scratch = mujoco.MjData(self.model)
        home = {}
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
                np.asarray(self.task.robots.arm.posture),
            )
            if residual > 1e-4:
                raise RuntimeError(f"{side} home pose unreachable (IK residual {residual:.2e})")
            home[side] = q
        return home

    def home_action(self) -> np.ndarray:
        """The channels of a relaxed operator holding both hands at the task's home pose."""
        return self.interface.action_for(self.task.home_hand_poses)

    def install_autonomy(self, layer: AutonomyLayer) -> None:
        """Append a layer to the autonomy chain (what shared-autonomy wrappers call)."""
        self.autonomy.append(layer)

    # -- gym API ----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        for side, ids in self.arms.items():
            data.qpos[ids.qpos_ids] = self._home_q[side]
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
        """Gather/scatter indices so one observation costs a handful of numpy calls."""
        model, layout = self.model, self.observation_layout
        gathers: dict[str, list[np.ndarray]] = {
            "q": [],
            "qd": [],
            "ee_pos": [],
            "ee_quat": [],
            "sensors": [],
        }
        for side, ctrl in self.arms.items():
            if not np.allclose(model.site_quat[ctrl.site_id], (1.0, 0.0, 0.0, 0.0)):
                raise ValueError(f"{side} end-effector site must be aligned with its body")
            gathers["q"].append(layout.slice(f"{side}/q"))
            gathers["qd"].append(layout.slice(f"{side}/qd"))
            gathers["ee_pos"].append(layout.slice(f"{side}/ee_pos"))
            gathers["ee_quat"].append(layout.slice(f"{side}/ee_quat"))
            gathers["sensors"] += [  # the order of self._sensor_slices
                layout.slice(f"{side}/ft_force"),
                layout.slice(f"{side}/ft_torque"),
            ]
            if self.task.robots.arm.touch_sensor is not None:
                gathers["sensors"].append(layout.slice(f"{side}/pad_normal_force"))
        self._obs_qpos = np.concatenate([ids.qpos_ids for ids in self.arms.values()])
        self._obs_qvel = np.concatenate([ids.dof_ids for ids in self.arms.values()])
        self._obs_sites = np.array([ids.site_id for ids in self.arms.values()])
        self._obs_bodies = model.site_bodyid[self._obs_sites]
        self._obs_sensordata = np.concatenate(
            [np.r_[sl] for side in self.sides for sl in self._sensor_slices[side]]
        )
        # Where the gathered values (grouped by quantity) go in the per-arm layout.
        order = ("q", "qd", "ee_pos", "ee_quat", "sensors")
        self._obs_robot_idx = np.concatenate([np.r_[sl] for key in order for sl in gathers[key]])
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
