"""cvq/BallShoot-v0: the robot of cvq/BallChase-v0 shoots the ball into a goal, from the camera
image (Asada, Noda, Tawaratsumida and Hosoda 1996, in continuous form).

The same simulator, robot and camera as BallChase (:class:`cvq.envs.base.RobotEnv`); the task
(:class:`cvq.envs.shoot_task.BallShootTask`: field, goal, goal line, starts) is its own.
"""
from __future__ import annotations

import math
from typing import Any, SupportsFloat

import numpy as np
from gymnasium import spaces

from cvq.envs import CAMERA_MODES
from cvq.envs.base import RobotEnv
from cvq.envs.camera import CameraModel, ball_in_robot_frame, segment_ball, segment_goal
from cvq.envs.rendering import RenderedCamera
from cvq.envs.shoot_collection import BallShootCollection
from cvq.envs.shoot_task import GOAL_SCORED, BallShootTask
from cvq.envs.task import BALL_ASSET, finite_float

__all__ = ["BallShootEnv", "BallShootTask"]

_OPTIONS = ("difficulty", "ball_position", "robot_pose")


class BallShootEnv(RobotEnv):
    """
    ## Description

    The robot of `cvq/BallChase-v0` (same body, motors, camera and frame rate) on a 6 m x 4 m
    field with a goal at the middle of the end line x = 3 m: a 1 m mouth between solid posts,
    0.5 m high, a yellow back panel 0.4 m behind the goal line. The robot must push the
    orange ball (which rolls and stops, with a little rolling friction) over the goal line,
    seeing only the ball and the goal in its camera image: the shooting task of Asada et al.
    (1996), with continuous state and torques.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the left and right wheel torques as fractions of the stall
    torque, exactly as in `cvq/BallChase-v0` (clipped; NaN raises `ValueError`).

    ## Observation Space

    `Box(0, [256, 220, 256, 220], (4,), float32)`: the ball's centroid (x, y) and the goal
    panel's centroid (x, y) in the 256 x 220 camera image, pixels. `goal_width=True` appends
    the goal's apparent width (its extent along x, px; 0 while it is out of view): 5-D,
    high 256.

    An object out of view keeps the centroid where it was last seen, pushed onto the image
    border nearest to it: the border it left by. A grid over the image then ends in cells
    that hold exactly the "lost" states, as Asada's robot kept "ball lost" and "goal lost"
    apart to the left and to the right: x = 0 is "lost to the left", x = 256 "to the right",
    y = 220 "below, under the robot's nose". The state stays a point of the same box, without
    a flag dimension or a sentinel value far outside it that would stretch the grid. An object
    not seen since `reset` (the goal, at a hard start) starts on the left or right border on
    the side where it is, at the image's middle row, as if glimpsed as the robot was put down.
    `info` tells seen from remembered (`ball_visible`, `goal_visible`).

    ## Rewards

    1 on the frame the ball's centre is on or past the goal line (x = 3 m) between the posts'
    inner faces (|y| < 0.5 m), else 0.

    ## Starting State

    `reset(options={"difficulty": d})`, d in [0, 1] (default: drawn uniform in [0, 1] at each
    reset, from the env's seeded generator). At 0 the ball lies 0.5 m in front of the goal
    line at its middle and the robot 0.45 m behind it, facing it and the goal (each position
    jittered by up to 0.1 m): driving straight scores. Each drawn value moves from there
    towards a uniform draw by the fraction d: at 1 the ball is anywhere on the field (0.3 m
    inside it, x <= 2.5 m), the robot anywhere within 2.5 m of it, its heading up to 0.6 rad off
    the ball; draws are repeated until the robot is inside the field and sees the whole ball.
    `options["ball_position"]` = (x, y) and `options["robot_pose"]` = (x, y, heading in
    radians) put them exactly (inside the field, at least 0.3 m apart); an unknown option or
    a bad value raises `ValueError` / `TypeError` naming it.

    ## Episode End

    Terminated when the goal is scored (`info["end"] == "goal"`, reward 1) or when the ball's
    centre leaves the field anywhere else (`info["end"] == "out_of_field"`, reward 0), past a
    post included. Truncated by `TimeLimit` after 600 frames (20 s). The goal out of view
    does not end the episode.

    ## Info

    `ball_visible`, `goal_visible`, `ball_area`, `goal_area` (px), `goal_width` (px),
    `ball_centroid`, `goal_centroid` (the observation's values, float64), `ball_world`
    (world x, y, m), `robot_pose` (world x, y in m and yaw in radians), `end` (None,
    `"goal"` or `"out_of_field"`).

    ## Offline data

    `env.unwrapped.collection()` is the env's recommended collection for offline replay, a
    `cvq.envs.shoot_collection.BallShootCollection`, which `cvq.data.collect(env, ...)` follows
    unless given another: held representative actions, and Learning from Easy Missions, the start
    difficulty ramping from 0 to 1 over the collection's first frames.

    ## Cameras

    `camera="render"` (default): pybullet's TinyRenderer draws the whole frame and colour
    segmentation finds the orange ball and the yellow panel. `camera="analytic"`: the Rust
    camera model projects the ball (as in BallChase) and the panel (a planar rectangle imaged
    as a quadrilateral, clipped to the image, its area centroid and width). They agree within
    1 px while neither object hides the other; the analytic camera does not model the ball
    hiding part of the panel.

    ## Arguments

    ```python
    import gymnasium as gym, cvq
    env = gym.make("cvq/BallShoot-v0", camera="analytic", goal_width=False)
    obs, info = env.reset(seed=0, options={"difficulty": 0.0})
    ```

    * `camera`: `"render"` or `"analytic"`.
    * `goal_width`: append the goal's apparent width to the observation (default False).
    * `render_mode`: `"rgb_array"` or `"human"`, as in `cvq/BallChase-v0`.

    ## Version History

    * v0: initial version.
    """

    def __init__(self, render_mode: str | None = None, camera: str = "render",
                 goal_width: bool = False) -> None:
        if camera not in CAMERA_MODES:
            raise ValueError(f"camera must be one of {CAMERA_MODES}, got {camera!r}")
        if not isinstance(goal_width, (bool, np.bool_)):
            raise TypeError(f"goal_width must be a bool, got {type(goal_width).__name__} "
                            f"{goal_width!r}")
        self._check_render_mode(render_mode)
        self.render_mode = render_mode
        self.camera_mode = camera
        self.goal_width = bool(goal_width)
        self.camera = cam = CameraModel()
        high = [cam.width, cam.height, cam.width, cam.height] + ([cam.width] if goal_width else [])
        self.observation_space = spaces.Box(np.zeros(len(high), np.float32),
                                            np.array(high, np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.task = BallShootTask(cam)
        self._open_scene(render_mode, self.task.load)
        self.task.rest(self.robot)
        self._renderer = RenderedCamera(self.sim, cam, BALL_ASSET)
        self._image = None
        self._last_render_time = 0.0
        self._last: list[tuple[float, float] | None] = [None, None]  # ball, goal

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        opts = self._reset_options(seed, options, _OPTIONS)
        difficulty = opts.get("difficulty")
        difficulty = (float(self.np_random.uniform(0.0, 1.0)) if difficulty is None
                      else self.task.check_difficulty(difficulty))
        ball, robot, heading = self.task.sample_start(self.np_random, difficulty)
        if opts.get("ball_position") is not None:
            ball = self.task.check_point("options['ball_position']", opts["ball_position"])
        if opts.get("robot_pose") is not None:
            pose = opts["robot_pose"]
            if isinstance(pose, (str, bytes)) or not hasattr(pose, "__len__") or len(pose) != 3:
                raise TypeError(f"options['robot_pose'] must be (x, y, heading), got {pose!r}")
            robot = self.task.check_point("options['robot_pose']", pose[:2])
            heading = finite_float("options['robot_pose'][2]", pose[2])
        if math.dist(ball, robot) < self.task.MIN_BALL_DISTANCE:
            raise ValueError(f"options put the ball {math.dist(ball, robot):.3f} m from the "
                             f"robot's centre; it must be at least "
                             f"{self.task.MIN_BALL_DISTANCE} m (the robot's body)")
        self.sim.restore()
        self.task.place(self.robot, ball, robot, heading)
        self._last = [None, None]
        obs, info = self._frame()
        info["difficulty"] = difficulty
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self._drive(action)
        obs, info = self._frame()
        end = info["end"]
        return obs, float(end == GOAL_SCORED), end is not None, False, info

    # ------------------------------------------------------------------ extras
    def collection(self) -> BallShootCollection:
        """The recommended collection of offline data on this env (see "Offline data")."""
        return BallShootCollection()

    def set_ball_velocity(self, velocity_xy: Any) -> None:
        """Set the ball rolling with world velocity ``(vx, vy)`` m/s (without slipping)."""
        v = np.asarray(velocity_xy, dtype=np.float64).reshape(-1)
        if v.shape != (2,) or not np.isfinite(v).all():
            raise ValueError(f"velocity_xy must be two finite numbers, got {velocity_xy!r}")
        r = self.camera.ball_radius
        self.sim.require().resetBaseVelocity(self.task.ball, [v[0], v[1], 0.0],
                                             [-v[1] / r, v[0] / r, 0.0])

    # ------------------------------------------------------------------ internals
    def _observe(self) -> tuple[Any, dict[str, Any]]:
        ball_robot, robot_pose, ball_pose = self._poses()
        pos, _, rot = self.robot.pose()
        self._image = None
        if self.camera_mode == "render":
            self._image = rgba = self._renderer.frame(self._camera_view())
            ball, goal = segment_ball(rgba), segment_goal(rgba)
        else:
            ball = self.camera.project_ball(ball_robot)
            goal = self.camera.project_panel(pos, rot, self.task.panel, self.robot.base_height)
        goal_centre = ball_in_robot_frame(pos, rot, (self.task.PANEL_X, 0.0, 0.0),
                                          self.robot.base_height)
        b = self._coordinate(0, ball.visible, ball.centroid, ball_robot[1])
        g = self._coordinate(1, goal.visible, goal.centroid, goal_centre[1])
        values = [*b, *g] + ([goal.width if goal.visible else 0.0] if self.goal_width else [])
        obs = np.array(values, dtype=np.float32)
        info = {
            "ball_visible": ball.visible,
            "goal_visible": goal.visible,
            "ball_area": ball.area,
            "goal_area": goal.area,
            "goal_width": goal.width,
            "ball_centroid": np.array(b),
            "goal_centroid": np.array(g),
            "ball_world": np.array(ball_pose[0][:2]),
            "robot_pose": np.array(robot_pose),
            "end": self.task.outcome(ball_pose[0][:2]),
        }
        return obs, info

    def _coordinate(self, k: int, visible: bool, centroid: tuple[float, float],
                    side: float) -> tuple[float, float]:
        """The observed centroid of object ``k`` (0 ball, 1 goal): where it is seen, else
        the last one seen pushed onto the nearest border, else (never seen since reset) the
        left or right border by the sign of ``side`` (its y in the robot frame)."""
        w, h = float(self.camera.width), float(self.camera.height)
        if visible:
            x, y = min(max(centroid[0], 0.0), w), min(max(centroid[1], 0.0), h)
            self._last[k] = (x, y)
            return x, y
        last = self._last[k]
        if last is None:
            return (0.0 if side > 0 else w), self.camera.cy
        x, y = last
        gaps = (x, w - x, y, h - y)
        nearest = gaps.index(min(gaps))
        return ((0.0, y), (w, y), (x, 0.0), (x, h))[nearest]
