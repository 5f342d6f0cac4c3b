"""The URLB domains as dm_control environments, and robot rewards from stored physics states.

``sc_envs`` imports this module (and with it mujoco and dm_control) only to make an env or to
relabel robot rewards, so it sets ``MUJOCO_GL`` before mujoco is first imported. Walker, cheetah
and quadruped are the tasks of URLB (Laskin et al., 2021, "URLB: Unsupervised Reinforcement
Learning Benchmark"): stock dm_control tasks where they exist; the URLB custom tasks (walker flip,
cheetah walk / walk_backward / run_backward, quadruped stand / jump) are small subclasses of the
stock ones. The custom XMLs of URLB differ from stock only visually, so the stock models are used.

The quadruped's reset and toe positions avoid BLAS (the stock ones round differently on different
CPUs; see :class:`QuadrupedMove`), so that a seeded quadruped rollout is the same on every machine.

The point-mass maze is ExORL's (its tasks are in :mod:`sc_envs.point_mass_maze`), the MJCF written
from ExORL's XML. One deliberate difference from ExORL: the top-left-room start draws from the task
RNG, not NumPy's global RNG, so that a seeded reset is reproducible. ``start="uniform"`` starts
anywhere in the free space instead (dataset collection needs it: from the URLB start, random play
never leaves the first room).
"""

from __future__ import annotations

import collections
import math
import os
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; avoids GLFW's DISPLAY warning

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base, cheetah, common, quadruped, walker
from dm_control.suite.utils import randomizers
from dm_control.utils import rewards

import sc_envs
from sc_envs.point_mass_maze import EVAL_GOALS, GEOMETRY, goal_reward, reach_reward, small_control, task_target
from sc_envs.tolerance import tolerance

MAZE = "point_mass_maze"
MAZE_TIME_LIMIT = 20.0
# Task built for the reward-free robot environment (its reward is discarded).
REWARD_FREE_TASK = {"walker": "stand", "cheetah": "run", "quadruped": "walk"}

WALKER_SPEEDS = {"stand": 0.0, "walk": walker._WALK_SPEED, "run": walker._RUN_SPEED}
WALKER_SPIN_SPEED = 5.0
CHEETAH_SPEEDS = {"walk": (2.0, 1.0), "run": (10.0, 1.0), "walk_backward": (2.0, -1.0), "run_backward": (10.0, -1.0)}
QUADRUPED_SPEEDS = {"walk": quadruped._WALK_SPEED, "run": quadruped._RUN_SPEED}
QUADRUPED_JUMP_HEIGHT = 1.0


class WalkerFlip(walker.PlanarWalker):
    """URLB ``walker_flip``: stand while spinning forward at angular momentum 5 about +y."""

    def __init__(self, random: Any = None) -> None:
        super().__init__(move_speed=WALKER_SPIN_SPEED, random=random)

    def get_reward(self, physics: walker.Physics) -> float:
        standing = rewards.tolerance(physics.torso_height(), bounds=(walker._STAND_HEIGHT, float("inf")),
                                     margin=walker._STAND_HEIGHT / 2)
        upright = (1 + physics.torso_upright()) / 2
        stand_reward = (3 * standing + upright) / 4
        spin = physics.named.data.subtree_angmom["torso"][1]
        move = rewards.tolerance(spin, bounds=(WALKER_SPIN_SPEED, float("inf")), margin=WALKER_SPIN_SPEED,
                                 value_at_margin=0, sigmoid="linear")
        return float(stand_reward * (5 * move + 1) / 6)


class CheetahSpeed(cheetah.Cheetah):
    """URLB cheetah speed tasks: reward clip(sign * v / speed, 0, 1)."""

    def __init__(self, speed: float, sign: float, random: Any = None) -> None:
        self._speed, self._sign = speed, sign
        super().__init__(random=random)

    def get_reward(self, physics: cheetah.Physics) -> float:
        return float(rewards.tolerance(self._sign * physics.speed(), bounds=(self._speed, float("inf")),
                                       margin=self._speed, value_at_margin=0, sigmoid="linear"))


class QuadrupedPhysics(quadruped.Physics):
    """dm_control's quadruped physics with the toe positions computed without BLAS.

    ``np.dot`` goes through OpenBLAS, whose kernel (and so the last bit of a product) depends on the
    CPU; summing the three products in NumPy gives the same bits on every machine."""

    def toe_positions(self) -> np.ndarray:
        torso_frame = self.named.data.xmat["torso"].reshape(3, 3)
        torso_to_toe = self.named.data.xpos[quadruped._TOES] - self.named.data.xpos["torso"]
        return (torso_to_toe[:, :, None] * torso_frame[None, :, :]).sum(axis=1)


class QuadrupedMove(quadruped.Move):
    """dm_control's ``quadruped.Move`` with a machine-independent start.

    The stock reset normalises a random quaternion with ``np.linalg.norm`` (a BLAS dot product):
    its last bit, and after a few hundred contact-rich steps the whole trajectory, changed with the
    CPU, so the same seed collected different quadruped datasets on different machines. Here the
    norm is ``math.hypot`` (IEEE arithmetic only); the random draws are the stock ones."""

    def initialize_episode(self, physics: quadruped.Physics) -> None:
        orientation = self.random.randn(4)
        orientation /= math.hypot(*orientation)
        quadruped._find_non_contacting_height(physics, orientation)
        super(quadruped.Move, self).initialize_episode(physics)


class QuadrupedStand(QuadrupedMove):
    """URLB ``quadruped_stand``: reward = upright."""

    def __init__(self, random: Any = None) -> None:
        super().__init__(desired_speed=0.0, random=random)

    def get_reward(self, physics: quadruped.Physics) -> float:
        return float(quadruped._upright_reward(physics))


class QuadrupedJump(QuadrupedMove):
    """URLB ``quadruped_jump``: upright times tolerance(com_z, (1, inf), margin 1, linear, 0.5)."""

    def __init__(self, random: Any = None) -> None:
        super().__init__(desired_speed=0.0, random=random)

    def get_reward(self, physics: quadruped.Physics) -> float:
        com_z = physics.named.data.sensordata["center_of_mass"][2]
        jump = rewards.tolerance(com_z, bounds=(QUADRUPED_JUMP_HEIGHT, float("inf")), margin=QUADRUPED_JUMP_HEIGHT,
                                 value_at_margin=0.5, sigmoid="linear")
        return float(quadruped._upright_reward(physics) * jump)


def _walker_task(task: str, random: Any) -> walker.PlanarWalker:
    return WalkerFlip(random) if task == "flip" else walker.PlanarWalker(WALKER_SPEEDS[task], random=random)


def _quadruped_task(task: str, random: Any) -> QuadrupedMove:
    if task == "stand":
        return QuadrupedStand(random)
    if task == "jump":
        return QuadrupedJump(random)
    return QuadrupedMove(QUADRUPED_SPEEDS[task], random=random)


def check_task(domain: str, task: str | None) -> None:
    """Raise a ValueError naming the known tasks when ``task`` is not one of the robot ``domain``'s."""
    if domain not in REWARD_FREE_TASK:
        raise ValueError(f"Unknown DMC robot domain {domain!r}; known domains: {', '.join(REWARD_FREE_TASK)}")
    if task is not None and task not in sc_envs.tasks(domain):
        raise ValueError(f"Unknown {domain} task {task!r}; known tasks: {', '.join(sc_envs.tasks(domain))}")


def load(domain: str, task: str | None = None, random: Any = None) -> control.Environment:
    """The URLB ``domain_task`` dm_control environment (flat observation, 1000 control steps).

    :param domain: ``point_mass_maze``, ``walker``, ``cheetah`` or ``quadruped``
    :param task: task whose reward the environment returns (``None``: a reward-free environment)
    :param random: seed or ``RandomState`` of the task
    """
    if domain == MAZE:
        return _load_maze(task, random)
    check_task(domain, task)
    name = task or REWARD_FREE_TASK[domain]
    kwargs: dict[str, Any] = {"flat_observation": True}
    if domain == "walker":
        physics = walker.Physics.from_xml_string(*walker.get_model_and_assets())
        return control.Environment(physics, _walker_task(name, random), time_limit=walker._DEFAULT_TIME_LIMIT,
                                   control_timestep=walker._CONTROL_TIMESTEP, **kwargs)
    if domain == "cheetah":
        physics = cheetah.Physics.from_xml_string(*cheetah.get_model_and_assets())
        speed, sign = CHEETAH_SPEEDS[name]
        return control.Environment(physics, CheetahSpeed(speed, sign, random), time_limit=cheetah._DEFAULT_TIME_LIMIT,
                                   **kwargs)
    floor = quadruped._DEFAULT_TIME_LIMIT * QUADRUPED_SPEEDS.get(name, quadruped._WALK_SPEED)
    physics = QuadrupedPhysics.from_xml_string(quadruped.make_model(floor_size=floor), common.ASSETS)
    return control.Environment(physics, _quadruped_task(name, random), time_limit=quadruped._DEFAULT_TIME_LIMIT,
                               control_timestep=quadruped._CONTROL_TIMESTEP, **kwargs)


# --- the point-mass maze --------------------------------------------------------------------------

_MAZE_MJCF = """
<mujoco model="point_mass_maze">
  <include file="./common/skybox.xml"/>
  <include file="./common/visual.xml"/>
  <include file="./common/materials.xml"/>
  <option timestep="0.02"/>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" range="-.29 .29" damping="1"/>
    <motor gear=".1" ctrlrange="-1 1" ctrllimited="true"/>
    <default class="wall"><geom type="box" material="site"/></default>
  </default>
  <worldbody>
    <light name="light" pos="0 0 1"/>
    <camera name="fixed" pos="0 0 .75" quat="1 0 0 0"/>
    <geom name="ground" type="plane" pos="0 0 0" size=".3 .3 .1" material="grid"/>
    <geom name="wall_x" type="plane" pos="-.3 0 .02" zaxis="1 0 0" size=".02 .3 .02" material="decoration"/>
    <geom name="wall_y" type="plane" pos="0 -.3 .02" zaxis="0 1 0" size=".3 .02 .02" material="decoration"/>
    <geom name="wall_neg_x" type="plane" pos=".3 0 .02" zaxis="-1 0 0" size=".02 .3 .02" material="decoration"/>
    <geom name="wall_neg_y" type="plane" pos="0 .3 .02" zaxis="0 -1 0" size=".3 .02 .02" material="decoration"/>
    <geom name="maze_y" class="wall" pos="0 0 .02" zaxis="0 1 0" size=".18 .02 .02"/>
    <geom name="maze_x" class="wall" pos="0 0 .02" zaxis="1 0 0" size=".02 .18 .02"/>
    <geom name="target" type="sphere" pos="{tx} {ty} .01" size=".015" material="target"
          contype="0" conaffinity="0"/>
    <body name="pointmass" pos="0 0 .01">
      <camera name="cam0" pos="0 -0.3 0.3" xyaxes="1 0 0 0 0.7 0.7"/>
      <joint name="root_x" type="slide" pos="0 0 0" axis="1 0 0"/>
      <joint name="root_y" type="slide" pos="0 0 0" axis="0 1 0"/>
      <geom name="pointmass" type="sphere" size=".01" material="self" mass=".3"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="t1"><joint joint="root_x" coef="1"/><joint joint="root_y" coef="0"/></fixed>
    <fixed name="t2"><joint joint="root_x" coef="0"/><joint joint="root_y" coef="1"/></fixed>
  </tendon>
  <actuator>
    <motor name="t1" tendon="t1"/>
    <motor name="t2" tendon="t2"/>
  </actuator>
</mujoco>
"""


class MazeTask(base.Task):
    """Reach a target (``reach_*``), an evaluation goal (``goal_NN``), or nothing (``task=None``)."""

    def __init__(self, task: str | None, random: int | np.random.RandomState | None = None) -> None:
        self.task_name = task
        self.target = np.asarray(task_target(task))
        self.start = "urlb"
        super().__init__(random=random)

    def initialize_episode(self, physics: MazePhysics) -> None:
        if self.start == "uniform":
            physics.data.qpos[:] = GEOMETRY.sample_free(self.random, 1)[0]
        elif self.start == "urlb":
            randomizers.randomize_limited_and_rotational_joints(physics, self.random)
            physics.data.qpos[0] = self.random.uniform(-0.29, -0.15)
            physics.data.qpos[1] = self.random.uniform(0.15, 0.29)
        else:
            raise ValueError(f"Unknown maze start {self.start!r}: expected 'urlb' or 'uniform'")
        physics.data.qvel[:] = 0
        physics.data.ctrl[:] = 0
        super().initialize_episode(physics)

    def get_observation(self, physics: MazePhysics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        obs["position"] = physics.position()
        obs["velocity"] = physics.velocity()
        return obs

    def get_reward(self, physics: MazePhysics) -> float:
        if self.task_name is None:
            return 0.0
        xy = physics.named.data.geom_xpos["pointmass"][:2]
        if self.task_name in EVAL_GOALS:
            return float(goal_reward(xy, EVAL_GOALS[self.task_name]))
        return float(reach_reward(xy, self.target) * small_control(physics.control()))


class MazePhysics(dm_mujoco.Physics):
    """Physics with the point-mass accessors of the stock suite."""

    def position(self) -> np.ndarray:
        return self.data.qpos.copy()

    def velocity(self) -> np.ndarray:
        return self.data.qvel.copy()


def _load_maze(task: str | None, random: Any) -> control.Environment:
    """The maze: 1000 steps of 0.02 s, flat observation (position, velocity)."""
    tx, ty = task_target(task)
    physics = MazePhysics.from_xml_string(_MAZE_MJCF.format(tx=tx, ty=ty), common.ASSETS)
    return control.Environment(physics, MazeTask(task, random=random), time_limit=MAZE_TIME_LIMIT,
                               flat_observation=True)


# --- batched relabelling from stored physics states, as ExORL relabels -----------------------------

def _walker_quantities(model: mujoco.MjModel, data: mujoco.MjData) -> Callable[[], list[float]]:
    torso = model.body("torso").id
    linvel = model.sensor("torso_subtreelinvel").adr[0]

    def read() -> list[float]:
        mujoco.mj_subtreeVel(model, data)
        return [data.xpos[torso, 2], data.xmat[torso, 8], data.sensordata[linvel], data.subtree_angmom[torso, 1]]

    return read


def _cheetah_quantities(model: mujoco.MjModel, data: mujoco.MjData) -> Callable[[], list[float]]:
    linvel = model.sensor("torso_subtreelinvel").adr[0]
    return lambda: [data.sensordata[linvel]]


def _quadruped_quantities(model: mujoco.MjModel, data: mujoco.MjData) -> Callable[[], list[float]]:
    torso = model.body("torso").id
    velocimeter = model.sensor("velocimeter").adr[0]
    com = model.sensor("center_of_mass").adr[0]
    return lambda: [data.xmat[torso, 8], data.sensordata[velocimeter], data.sensordata[com + 2]]


_QUANTITIES = {"walker": _walker_quantities, "cheetah": _cheetah_quantities, "quadruped": _quadruped_quantities}


def physics_quantities(domain: str, states: np.ndarray) -> np.ndarray:
    """The reward-relevant quantities of each stored physics state, shape (N, k).

    Each state is written into a fresh ``MjData`` (as ``reset_context`` does: ctrl = 0) and
    ``mj_forward`` recomputes positions, velocities and sensors. walker: (h, up, vx, L);
    cheetah: (vx,); quadruped: (up, vx, com_z).
    """
    model = load(domain).physics.model.ptr
    data = mujoco.MjData(model)
    read = _QUANTITIES[domain](model, data)
    nq, nv, na = model.nq, model.nv, model.na
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != nq + nv + na:
        raise ValueError(f"{domain} physics states must have shape (N, {nq + nv + na}), got {states.shape}")
    out = np.empty((len(states), len(read())))
    for i, state in enumerate(states):
        data.qpos[:] = state[:nq]
        data.qvel[:] = state[nq:nq + nv]
        data.act[:] = state[nq + nv:]
        mujoco.mj_forward(model, data)
        out[i] = read()
    return out


def reward_from_quantities(domain: str, task: str, q: np.ndarray) -> np.ndarray:
    """Closed-form URLB rewards from ``physics_quantities`` output."""
    check_task(domain, task)
    if domain == "walker":
        h, up, vx, spin = q.T
        standing = tolerance(h, walker._STAND_HEIGHT, np.inf, margin=walker._STAND_HEIGHT / 2)
        stand = (3 * standing + (1 + up) / 2) / 4
        if task == "stand":
            return stand
        speed, value = (spin, WALKER_SPIN_SPEED) if task == "flip" else (vx, WALKER_SPEEDS[task])
        move = np.clip(speed / value, 0.0, 1.0)
        return stand * (5 * move + 1) / 6
    if domain == "cheetah":
        speed, sign = CHEETAH_SPEEDS[task]
        return np.clip(sign * q[:, 0] / speed, 0.0, 1.0)
    up, vx, com_z = q.T
    upright = (1 + up) / 2
    if task == "stand":
        return upright
    if task == "jump":
        return upright * tolerance(com_z, QUADRUPED_JUMP_HEIGHT, np.inf, margin=QUADRUPED_JUMP_HEIGHT,
                                   sigmoid="linear", value_at_margin=0.5)
    s = QUADRUPED_SPEEDS[task]
    return upright * tolerance(vx, s, np.inf, margin=s, sigmoid="linear", value_at_margin=0.5)
