"""The task of cvq/BallShoot-v0: the field, the goal, the ball, the goal-line test and the
starts by difficulty (see :class:`cvq.envs.ball_shoot.BallShootEnv`)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cvq._pybullet import pybullet
from cvq.envs.camera import CameraModel
from cvq.envs.robot import DiffDriveRobot
from cvq.envs.sim import Sim
from cvq.envs.task import load_ball, finite_float

__all__ = ["BallShootTask", "GOAL_SCORED", "OUT_OF_FIELD"]

#: ``info["end"]`` when the ball's centre crossed the goal line between the posts
GOAL_SCORED = "goal"
#: ``info["end"]`` when the ball's centre left the field anywhere else
OUT_OF_FIELD = "out_of_field"


class BallShootTask:
    """The field (x in [-3, 3] m, y in [-2, 2] m), the goal at the middle of its end line
    x = 3 (``assets/goal.urdf``: a 1 m mouth between solid posts, a yellow back panel 0.4 m
    behind the line), the ball, the goal-line test and the random start."""

    HALF_LENGTH = 3.0  # the field's end lines at x = -3 and x = 3 (the goal line) m
    HALF_WIDTH = 2.0  # its side lines at y = -2 and y = 2 m
    GOAL_LINE_X = 3.0
    MOUTH_HALF_WIDTH = 0.5  # between the posts' inner faces, m
    # the panel's front face (what the camera sees), from goal.urdf
    PANEL_X, PANEL_HALF_WIDTH, PANEL_HEIGHT = 3.4, 0.55, 0.5
    MIN_BALL_DISTANCE = 0.3  # closer and the ball would overlap the robot's body
    # the easy start: the ball this far in front of the goal line (m), the robot this far
    # behind the ball (centre to centre, m), each jittered by up to +-EASY_JITTER m
    EASY_BALL = 0.5
    EASY_ROBOT = 0.45
    EASY_JITTER = 0.1
    FIELD_MARGIN = 0.3  # starts keep the ball and the robot this far inside the field, m
    FAR_ROBOT = 2.5  # the farthest the robot starts from the ball at difficulty 1, m
    START_DRAWS = 1000

    def __init__(self, camera: CameraModel) -> None:
        self.camera = camera
        h, x, w = self.PANEL_HEIGHT, self.PANEL_X, self.PANEL_HALF_WIDTH
        #: the panel's front face, world frame, in order around it
        self.panel = [(x, -w, 0.0), (x, -w, h), (x, w, h), (x, w, 0.0)]

    def load(self, sim: Sim) -> None:
        """The ball (parked far away) and the goal, fixed at the middle of the goal line."""
        self.sim = sim
        self.ball = load_ball(sim, self.camera)
        self.goal = sim.load("goal.urdf", (self.GOAL_LINE_X, 0.0, 0.0), fixed=True,
                             lateralFriction=0.5, restitution=0.3)

    def rest(self, robot: DiffDriveRobot) -> None:
        """Record the robot's settled height and tilt: every start puts it down as it rests."""
        pos, orn = self.sim.base_pose(robot.body)
        roll, pitch, _ = self.sim.euler(orn)
        self._rest = (float(pos[2]), float(roll), float(pitch))

    # ------------------------------------------------------------------ the goal line
    def outcome(self, ball_xy: tuple[float, float]) -> str | None:
        """:data:`GOAL_SCORED` once the ball's centre is on or past the goal line between the
        posts, :data:`OUT_OF_FIELD` once it is outside the field anywhere else, else None."""
        x, y = ball_xy
        if x >= self.GOAL_LINE_X and abs(y) < self.MOUTH_HALF_WIDTH:
            return GOAL_SCORED
        if abs(x) > self.HALF_LENGTH or abs(y) > self.HALF_WIDTH:
            return OUT_OF_FIELD
        return None

    # ------------------------------------------------------------------ starts
    @staticmethod
    def check_difficulty(value: Any) -> float:
        d = finite_float("options['difficulty']", value)
        if not 0.0 <= d <= 1.0:
            raise ValueError(f"options['difficulty'] must be in [0, 1], got {d}")
        return d

    def check_point(self, name: str, value: Any) -> tuple[float, float]:
        """``value`` as a point (x, y) inside the field, or an error naming ``name``."""
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise TypeError(f"{name} must be a pair (x, y) in metres, got {value!r}")
        if len(value) != 2:
            raise ValueError(f"{name} must be a pair (x, y), got {len(value)} values")
        x, y = finite_float(f"{name}[0]", value[0]), finite_float(f"{name}[1]", value[1])
        if not (abs(x) < self.HALF_LENGTH and abs(y) < self.HALF_WIDTH):
            raise ValueError(f"{name} must be inside the field, |x| < {self.HALF_LENGTH} and "
                             f"|y| < {self.HALF_WIDTH} m, got ({x}, {y})")
        return x, y

    def in_view(self, ball_xy: tuple[float, float], robot_xy: tuple[float, float],
                heading: float) -> bool:
        """Whether the camera model shows the whole ball from the robot at rest there."""
        dx, dy = ball_xy[0] - robot_xy[0], ball_xy[1] - robot_xy[1]
        c, s = math.cos(heading), math.sin(heading)
        return self.camera.project_ball((c * dx + s * dy, -s * dx + c * dy,
                                         self.camera.ball_radius)).fully_in_view

    def sample_start(self, rng: np.random.Generator, difficulty: float
                     ) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(ball x, y), (robot x, y), robot heading (rad) at ``difficulty``: each drawn value
        moves from the easy start (difficulty 0) towards a uniform draw (difficulty 1) by the
        fraction ``difficulty``; drawn again until the robot is inside the field, clear of the
        ball and the goal, and sees the whole ball."""
        d, m, j = difficulty, self.FIELD_MARGIN, self.EASY_JITTER
        lx, ly = self.HALF_LENGTH - m, self.HALF_WIDTH - m
        for _ in range(self.START_DRAWS):
            easy = (self.GOAL_LINE_X - self.EASY_BALL + rng.uniform(-j, j), rng.uniform(-j, j))
            anywhere = (rng.uniform(-lx, self.GOAL_LINE_X - self.EASY_BALL), rng.uniform(-ly, ly))
            ball = (easy[0] + d * (anywhere[0] - easy[0]), easy[1] + d * (anywhere[1] - easy[1]))
            # behind the ball, seen from the goal's centre, and facing the ball
            behind = math.atan2(ball[1], ball[0] - self.GOAL_LINE_X)
            angle = behind + d * rng.uniform(-math.pi, math.pi)
            reach = self.EASY_ROBOT + rng.uniform(-j, j) * (1.0 - d) \
                + d * rng.uniform(0.0, self.FAR_ROBOT - self.EASY_ROBOT)
            robot = (ball[0] + reach * math.cos(angle), ball[1] + reach * math.sin(angle))
            facing = math.atan2(ball[1] - robot[1], ball[0] - robot[0])
            heading = facing + d * rng.uniform(-0.6, 0.6)
            if (abs(robot[0]) <= lx and abs(robot[1]) <= ly
                    and math.dist(robot, ball) >= self.MIN_BALL_DISTANCE
                    and self.in_view(ball, robot, heading)):
                return ball, robot, heading
        raise RuntimeError(f"no start drawn at difficulty {difficulty} in "
                           f"{self.START_DRAWS} draws")

    def place(self, robot: DiffDriveRobot, ball_xy: tuple[float, float],
              robot_xy: tuple[float, float], heading: float) -> None:
        """The ball at rest at ``ball_xy``, the robot at rest at ``robot_xy`` facing
        ``heading`` (rad), as it rests on its wheels."""
        p = self.sim.require()
        z, roll, pitch = self._rest
        p.resetBasePositionAndOrientation(
            robot.body, [robot_xy[0], robot_xy[1], z],
            pybullet.getQuaternionFromEuler([roll, pitch, heading]))
        p.resetBaseVelocity(robot.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        p.resetBasePositionAndOrientation(self.ball, [ball_xy[0], ball_xy[1],
                                                      self.camera.ball_radius],
                                          [0.0, 0.0, 0.0, 1.0])
        p.resetBaseVelocity(self.ball, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
