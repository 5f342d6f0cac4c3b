"""The URLB/ExORL four-room point-mass maze as a dm_control domain (URLB_TASKS.md section 1).

The MJCF is written from the geometry in URLB_TASKS.md 1.1. One deliberate difference from
ExORL: the top-left-room start draws from the task RNG, not NumPy's global RNG, so that a seeded
reset is reproducible. ``start="uniform"`` starts anywhere in the free space instead (dataset
collection needs it: from the URLB start, random play never leaves the first room).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base, common
from dm_control.suite.utils import randomizers

from sc_envs.geometry import Box2D, MazeGeometry
from sc_envs.tolerance import tolerance

TIME_LIMIT = 20.0
POINT_RADIUS = 0.01
WALL_HALF_WIDTH = 0.02
ARM_HALF_LENGTH = 0.18
JOINT_LIMIT = 0.29

REACH_TARGETS: dict[str, tuple[float, float]] = {
    "reach_top_left": (-0.15, 0.15),
    "reach_top_right": (0.15, 0.15),
    "reach_bottom_left": (-0.15, -0.15),
    "reach_bottom_right": (0.15, -0.15),
}
# CA goals.py MazeMultiGoal order: per room the centre, two diagonal and two off-diagonal corners.
_ROOM_SIGNS = ((-1, 1), (1, 1), (-1, -1), (1, -1))
_ROOM_OFFSETS = ((0.15, 0.15), (0.22, 0.22), (0.08, 0.08), (0.22, 0.08), (0.08, 0.22))
EVAL_GOALS: dict[str, tuple[float, float]] = {
    f"goal_{5 * room + k:02d}": (sx * ox, sy * oy)
    for room, (sx, sy) in enumerate(_ROOM_SIGNS)
    for k, (ox, oy) in enumerate(_ROOM_OFFSETS)
}
TASKS: tuple[str, ...] = (*REACH_TARGETS, *EVAL_GOALS)

_reach = JOINT_LIMIT
_arm = ARM_HALF_LENGTH + POINT_RADIUS
_half = WALL_HALF_WIDTH + POINT_RADIUS
GEOMETRY = MazeGeometry(
    bounds=Box2D(-_reach, _reach, -_reach, _reach),
    obstacles=(Box2D(-_arm, _arm, -_half, _half), Box2D(-_half, _half, -_arm, _arm)),
)

_MJCF = """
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


def task_target(task: str | None) -> tuple[float, float]:
    """xy of the task's target (the first reach target for the reward-free env, for rendering)."""
    if task is None:
        return REACH_TARGETS["reach_top_left"]
    if task in REACH_TARGETS:
        return REACH_TARGETS[task]
    if task in EVAL_GOALS:
        return EVAL_GOALS[task]
    raise ValueError(f"Unknown point_mass_maze task {task!r}; known tasks: {', '.join(TASKS)}")


def reach_reward(xy: np.ndarray, target: tuple[float, float] | np.ndarray) -> np.ndarray:
    """``near`` term of the reach tasks (URLB_TASKS.md 1.3): tolerance(dist, (0, .015), margin .015)."""
    dist = np.linalg.norm(np.asarray(xy, dtype=np.float64) - np.asarray(target), axis=-1)
    return tolerance(dist, 0.0, 0.015, margin=0.015)


def goal_reward(xy: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """Evaluation-goal reward (URLB_TASKS.md 1.4): tolerance(dist, (0, .03), margin .03), no control term."""
    dist = np.linalg.norm(np.asarray(xy, dtype=np.float64) - np.asarray(goal), axis=-1)
    return tolerance(dist, 0.0, 0.03, margin=0.03)


def small_control(ctrl: np.ndarray) -> np.ndarray:
    """``(mean_i (1 - ctrl_i^2) + 4) / 5``: the reach tasks' control factor (URLB_TASKS.md 1.3)."""
    ctrl_term = tolerance(np.asarray(ctrl), 0.0, 0.0, margin=1.0, sigmoid="quadratic", value_at_margin=0.0)
    return (np.mean(ctrl_term, axis=-1) + 4) / 5


def physics_reward(physics_states: np.ndarray, task: str) -> np.ndarray:
    """Relabelled reward of stored physics states (N, 4), as ExORL does it (ctrl = 0)."""
    xy = np.asarray(physics_states)[:, :2]
    if task in EVAL_GOALS:
        return goal_reward(xy, EVAL_GOALS[task])
    return reach_reward(xy, task_target(task))


def success(physics_states: np.ndarray, task: str) -> np.ndarray:
    """Whether each state is within the task's tolerance bound of its target (0.03 goals, 0.015 reach)."""
    bound = 0.03 if task in EVAL_GOALS else 0.015
    return np.linalg.norm(np.asarray(physics_states)[:, :2] - np.asarray(task_target(task)), axis=-1) <= bound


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


def load(task: str | None = None, random: int | np.random.RandomState | None = None) -> control.Environment:
    """The maze as a dm_control ``control.Environment`` (1000 steps of 0.02 s, flat observation)."""
    tx, ty = task_target(task)
    physics = MazePhysics.from_xml_string(_MJCF.format(tx=tx, ty=ty), common.ASSETS)
    return control.Environment(physics, MazeTask(task, random=random), time_limit=TIME_LIMIT, flat_observation=True)
