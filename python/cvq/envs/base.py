"""What cvq's robot environments share (panda-gym's split: one env class per task over the
same sim, robot and camera): the frame rate and physics settings, the wheel action, the
third-person view, the camera image and the poses the observations start from.

A subclass sets ``self.camera`` (:class:`CameraModel`), ``self.task`` (with a ``ball`` body
and a ``load(sim)``), ``self._renderer`` (:class:`RenderedCamera`), ``self._image`` and
``self._last_render_time``, and calls :meth:`RobotEnv._open_scene` once.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from cvq.envs.camera import CameraModel, ball_in_robot_frame, ground_point
from cvq.envs.rendering import Pose, RenderedCamera
from cvq.envs.robot import DiffDriveRobot
from cvq.envs.sim import Sim

__all__ = ["RobotEnv"]


class RobotEnv(gym.Env):
    """The two-wheeled robot with its camera on pybullet, under some task; see
    :class:`cvq.envs.ball_chase.BallChaseEnv` for the robot, the camera and the action."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    FRAME_DT = 1.0 / 30.0
    SUBSTEPS = 4  # 1/120 s physics steps: the analytic step's cost grows with their number
    SOLVER_ITERATIONS = 20  # pybullet's default 50 costs more per step for no visible change
    SETTLE_STEPS = 120  # single sub-steps for the robot to come to rest on its wheels
    # the third-person view (render()) and the GUI's camera: from 1.8 m behind the robot and
    # 1.3 m up, looking at the floor 1 m ahead of it
    CHASE_LOOK_AHEAD = 1.0
    CHASE_DISTANCE = 3.09
    CHASE_PITCH_DEG = -24.9

    camera: CameraModel
    task: Any
    _renderer: RenderedCamera
    _image: NDArray[np.uint8] | None
    _last_render_time: float
    _observe: Callable[[], tuple[Any, dict[str, Any]]]

    def _check_render_mode(self, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")

    def _open_scene(self, render_mode: str | None, load: Callable[[Sim], None]) -> None:
        """The simulator, the floor, the robot and what ``load`` puts into the scene, settled."""
        self.sim = Sim(render_mode == "human", time_step=self.FRAME_DT, substeps=self.SUBSTEPS,
                       solver_iterations=self.SOLVER_ITERATIONS)
        self.sim.load("floor.urdf", fixed=True, lateralFriction=1.0)
        self.robot = DiffDriveRobot(self.sim)
        load(self.sim)
        self.sim.settle(self.SETTLE_STEPS)
        self.robot.settled()

    def _reset_options(self, seed: int | None, options: Any,
                       known: tuple[str, ...]) -> Mapping[str, Any]:
        """Seed the env's generator (``gym.Env.reset``) and return the reset ``options`` (a
        mapping, ``{}`` for None), or TypeError / ValueError naming what is wrong."""
        super().reset(seed=seed)
        self.sim.require()
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = set(options) - set(known)
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: "
                             + ", ".join(repr(k) for k in known))
        return options

    def _frame(self) -> tuple[Any, dict[str, Any]]:
        """The observation and info of the current frame (the subclass's ``_observe``), shown
        in the GUI when there is one."""
        obs, info = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _drive(self, action: Any) -> None:
        """One frame of the wheel torques of ``action`` (clipped to [-1, 1])."""
        # the action a policy or cvq's collection sends, a float32 or float64 array of shape
        # (2,), skips the generic checks: tolist() gives the same doubles as asarray(float64),
        # and a NaN (x != x) takes the generic path to its error
        if type(action) is np.ndarray and action.shape == (2,) and action.dtype.char in "fd":
            left, right = action.tolist()
            if left != left or right != right:
                left, right = self._checked_action(action)
        else:
            left, right = self._checked_action(action)
        self.sim.require()
        self.robot.drive(min(max(left, -1.0), 1.0), min(max(right, -1.0), 1.0))
        self.sim.step()  # SUBSTEPS internal steps of FRAME_DT / SUBSTEPS

    @staticmethod
    def _checked_action(action: Any) -> tuple[float, float]:
        """(left, right) of any action :meth:`step` accepts, or TypeError / ValueError."""
        if action is None:
            raise TypeError("action must be two numbers (left, right wheel torque), got None")
        if isinstance(action, np.ndarray) and action.dtype.kind == "c":
            raise TypeError(f"action must be real, got a {action.dtype} array")
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"action must be two numbers (left, right wheel torque), got "
                            f"{action!r}") from None
        if a.shape != (2,):
            a = a.reshape(-1)
            if a.shape != (2,):
                raise ValueError(f"action must have 2 elements, got shape {np.shape(action)}")
        if np.isnan(a).any():
            raise ValueError(f"action contains NaN: {action!r}")
        return float(a[0]), float(a[1])

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to "
                            "gymnasium.make")
            return None
        sim = self.sim
        sim.require()
        pos = sim.base_pose(self.robot.body)[0]
        heading = self.robot.heading()
        target = (*ground_point((pos[0], pos[1]), heading, self.CHASE_LOOK_AHEAD, 0.0), 0.0)
        yaw = math.degrees(heading) - 90.0  # pybullet's camera yaw 0 looks along +y
        if self.render_mode == "human":
            sim.point_gui_camera(target, yaw, self.CHASE_DISTANCE, self.CHASE_PITCH_DEG)
            # pace at render_fps so the motion plays in real time
            wait = 1.0 / self.metadata["render_fps"] - (time.perf_counter() - self._last_render_time)
            if wait > 0:
                time.sleep(wait)
            self._last_render_time = time.perf_counter()
            return None
        W, H = 320, 240
        view = sim.chase_view(target, yaw, self.CHASE_DISTANCE, self.CHASE_PITCH_DEG)
        proj = sim.require().computeProjectionMatrixFOV(50.0, W / H, 0.05, 30.0)
        frame = np.array(sim.image(W, H, view, proj)[..., :3])
        inset = self.camera_image()[::2, ::2]
        h, w = inset.shape[:2]
        frame[2:2 + h, W - 2 - w:W - 2] = inset
        frame[1, W - 3 - w:W - 1] = 255
        frame[2 + h, W - 3 - w:W - 1] = 255
        frame[1:3 + h, W - 3 - w] = 255
        frame[1:3 + h, W - 2] = 255
        return frame

    def close(self) -> None:
        self._renderer.close()
        self.sim.close()

    def camera_image(self) -> NDArray[np.uint8]:
        """The robot camera's current (220, 256, 3) uint8 RGB image (a copy)."""
        if self._image is None:
            self._image = self._render_camera()
        return self._image[..., :3].copy()

    def _camera_view(self) -> list[float]:
        """The view matrix of the robot's camera at the current pose."""
        pos, _, rot = self.robot.pose()
        return self.camera.core.view_matrix(pos, rot, self.robot.base_height)

    def _render_camera(self) -> NDArray[np.uint8]:
        return self._renderer.frame(self._camera_view())

    def _poses(self) -> tuple[tuple[float, float, float], tuple[float, float, float],
                              Pose]:
        """(ball centre in the robot frame, robot (x, y, yaw) in the world, the ball's pose in
        the world as pybullet reports it)."""
        sim = self.sim
        pos, orn, rot = self.robot.pose()
        ball = sim.base_pose(self.task.ball)
        in_robot = ball_in_robot_frame(pos, rot, ball[0], self.robot.base_height)
        yaw = sim.euler(orn)[2]
        return in_robot, (pos[0], pos[1], yaw), ball

