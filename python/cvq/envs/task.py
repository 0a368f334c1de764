"""The task of cvq/BallChase-v0: the ball, the goal test, reward, termination and the start."""
from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from cvq.envs import GOAL
from cvq.envs.camera import (BallImage, CameraModel, ball_in_robot_frame, ground_point,
                             planar_to_world)
from cvq.envs.robot import DiffDriveRobot
from cvq.envs.sim import Sim

__all__ = ["BallChaseTask", "BALL_ASSET", "load_ball", "finite_float"]

#: the ball's URDF (the renderer's ball stage loads it too)
BALL_ASSET = "ball.urdf"


def finite_float(name: str, value: Any) -> float:
    """``value`` as a finite float, or a TypeError / ValueError that names ``name``."""
    if isinstance(value, (str, bytes, bool, np.bool_, complex, np.complexfloating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} "
                        f"{value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def load_ball(sim: Sim, camera: CameraModel) -> int:
    """The ball put into ``sim``'s scene, parked far away (a reset moves it into place): a
    little rolling friction and damping, so that a pushed ball slows down and stops."""
    return sim.load(BALL_ASSET, (40.0, 40.0, camera.ball_radius),
                    lateralFriction=0.5, rollingFriction=0.003, spinningFriction=0.001,
                    restitution=0.3, linearDamping=0.05, angularDamping=0.05)


class BallChaseTask:
    """The task: the ball (``assets/ball.urdf``), the goal test, reward, termination and the
    random start; see :class:`BallChaseEnv` for what each argument means."""

    BALL_ASSET = BALL_ASSET
    MIN_BALL_DISTANCE = 0.3  # closer and the ball would overlap the robot's body
    WIDEST_BEARING_STEPS = 30  # bisection steps of widest_bearing: 90 / 2^30 degrees
    MAX_PUSH_SPEED = 30.0  # m/s, a hard kick; far beyond it the physics breaks down

    def __init__(self, camera: CameraModel, goal_tolerance: float = 10.0,
                 lost_penalty: float = 0.0,
                 start_distance_range: tuple[float, float] = (0.8, 3.0),
                 start_bearing_range: float = 35.0, terminate_on_goal: bool = True) -> None:
        tol = finite_float("goal_tolerance", goal_tolerance)
        if not tol > 0:
            raise ValueError(f"goal_tolerance must be positive, got {tol}")
        penalty = finite_float("lost_penalty", lost_penalty)
        if isinstance(start_distance_range, (str, bytes)) or not hasattr(start_distance_range,
                                                                        "__len__"):
            raise TypeError(f"start_distance_range must be a pair (low, high) of distances in "
                            f"metres, got {start_distance_range!r}")
        if len(start_distance_range) != 2:
            raise ValueError(f"start_distance_range must be a pair (low, high), got "
                             f"{len(start_distance_range)} values")
        lo = finite_float("start_distance_range[0]", start_distance_range[0])
        hi = finite_float("start_distance_range[1]", start_distance_range[1])
        if not self.MIN_BALL_DISTANCE <= lo <= hi <= camera.far:
            raise ValueError(f"start_distance_range must satisfy {self.MIN_BALL_DISTANCE} <= "
                             f"low <= high <= {camera.far} (metres; closer the ball overlaps "
                             f"the robot, farther it is beyond the camera's far plane), "
                             f"got ({lo}, {hi})")
        bearing_range = finite_float("start_bearing_range", start_bearing_range)
        if not 0.0 <= bearing_range <= 180.0:
            raise ValueError(f"start_bearing_range must be in [0, 180] degrees, got "
                             f"{bearing_range}")
        if not isinstance(terminate_on_goal, (bool, np.bool_)):
            raise TypeError(f"terminate_on_goal must be a bool, got "
                            f"{type(terminate_on_goal).__name__} {terminate_on_goal!r}")
        self.goal_tolerance = tol
        self.lost_penalty = penalty
        self.start_distance_range = (lo, hi)
        self.start_bearing_range = bearing_range
        self.terminate_on_goal = bool(terminate_on_goal)
        self.camera = camera

    def load(self, sim: Sim) -> None:
        """Put the ball into ``sim``'s scene, parked far away while the robot settles (a reset
        moves it into place)."""
        self.sim = sim
        self.ball = load_ball(sim, self.camera)

    def rest(self, robot: DiffDriveRobot) -> None:
        """Record the robot's pose at rest, where every reset puts it, once the scene has
        settled: :meth:`start_image` projects the ball from it."""
        pos, _, rot = robot.pose()
        self._rest = (pos, robot.heading(), rot, robot.base_height)

    def check_distance(self, name: str, distance: Any) -> float:
        """``distance`` as a float in [MIN_BALL_DISTANCE, the camera's far plane], or an error
        naming ``name``."""
        d = finite_float(name, distance)
        if not self.MIN_BALL_DISTANCE <= d <= self.camera.far:
            raise ValueError(f"{name} must be in [{self.MIN_BALL_DISTANCE}, {self.camera.far}] m "
                             f"(closer the ball overlaps the robot's body, farther it is beyond "
                             f"the camera's far plane), got {d}")
        return d

    def start_image(self, distance: float, bearing: float) -> BallImage:
        """The ball's image (camera model) once a reset puts it ``distance`` m away at
        ``bearing`` degrees from the robot at rest: what the analytic camera observes."""
        pos, heading, rot, base_height = self._rest
        x, y = ground_point((pos[0], pos[1]), heading, distance, bearing)
        ball = ball_in_robot_frame(pos, rot, (x, y, self.camera.ball_radius), base_height)
        return self.camera.project_ball(ball)

    def widest_bearing(self, distance: float, side: float = 1.0) -> float:
        """The widest bearing (degrees, to the left; to the right with ``side=-1``, as a
        negative number) at which a reset shows a ball ``distance`` m away at least in part
        (bisection on :meth:`start_image` between 0 and 90 degrees)."""
        d = self.check_distance("distance", distance)
        sign = -1.0 if side < 0 else 1.0
        lo, hi = 0.0, 90.0
        for _ in range(self.WIDEST_BEARING_STEPS):
            mid = 0.5 * (lo + hi)
            if self.start_image(d, sign * mid).visible:
                lo = mid
            else:
                hi = mid
        return sign * lo

    def check_start(self, distance: float | None, bearing: float | None) -> None:
        """Refuse reset options that put the ball where the camera cannot see it: a bearing
        beyond the widest one seen at the given distance or, with the distance drawn, at the
        nearest start distance (the widest of the start range)."""
        if bearing is None:
            return
        d = self.start_distance_range[0] if distance is None else distance
        if self.start_image(d, bearing).visible:
            return
        limit = abs(self.widest_bearing(d, bearing))
        where = (f"at ball_distance {d} m" if distance is not None else
                 f"at any distance of start_distance_range {self.start_distance_range} m")
        raise ValueError(f"options['ball_bearing'] must be within [-{limit:.2f}, {limit:.2f}] "
                         f"degrees to show the ball {where}, got {bearing}")

    def sample_start(self, rng: np.random.Generator, distance: float | None,
                     bearing: float | None) -> tuple[float, float]:
        """The ball's start (distance m, bearing deg) from the robot at rest: the given values,
        the others drawn from the start ranges until the ball is fully in view and more than
        2 * goal_tolerance from the goal."""
        if distance is not None and bearing is not None:
            return float(distance), float(bearing)
        lo, hi = self.start_distance_range
        br = self.start_bearing_range
        r = self.camera.ball_radius
        for _ in range(1000):
            d = float(rng.uniform(lo, hi)) if distance is None else float(distance)
            b = float(rng.uniform(-br, br)) if bearing is None else float(bearing)
            if d < self.MIN_BALL_DISTANCE:
                continue
            img = self.camera.project_ball((*ground_point((0.0, 0.0), 0.0, d, b), r))
            if img.fully_in_view and math.dist(img.centroid, GOAL) > 2 * self.goal_tolerance:
                return d, b
        # a fixed option no draw puts fully in view and away from the goal: keep the ball at
        # least in view (check_start made sure it can be)
        if distance is None and bearing is None:
            gym.logger.warn(f"no ball position in start_distance_range {self.start_distance_range}"
                            f" and start_bearing_range {br} is fully in view; the episode "
                            f"starts with the ball at {d:.2f} m, {b:.1f} deg")
        elif not self.start_image(d, b).visible:
            d, b = (lo, b) if distance is None else (d, 0.0)
        return d, b

    def place_ball(self, robot: DiffDriveRobot, distance: float, bearing: float) -> None:
        """The ball at rest ``distance`` m from the robot's centre, ``bearing`` degrees to its
        left (negative: right)."""
        pos = self.sim.base_pose(robot.body)[0]
        x, y = ground_point((pos[0], pos[1]), robot.heading(), distance, bearing)
        p = self.sim.require()
        p.resetBasePositionAndOrientation(self.ball, [x, y, self.camera.ball_radius],
                                          [0.0, 0.0, 0.0, 1.0])
        p.resetBaseVelocity(self.ball, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def push_ball(self, robot: DiffDriveRobot, velocity_xy: Any) -> None:
        """Set the ball rolling with ``velocity_xy`` (robot frame, m/s)."""
        if velocity_xy is None or isinstance(velocity_xy, (str, bytes)):
            raise TypeError(f"velocity_xy must be two numbers (vx, vy), got {velocity_xy!r}")
        try:
            v = np.asarray(velocity_xy, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError(f"velocity_xy must be two numbers (vx, vy), got "
                            f"{velocity_xy!r}") from None
        if v.shape != (2,) or not np.isfinite(v).all():
            raise ValueError(f"velocity_xy must be two finite numbers, got {velocity_xy!r}")
        speed = math.hypot(v[0], v[1])
        if speed > self.MAX_PUSH_SPEED:
            raise ValueError(f"velocity_xy must be at most {self.MAX_PUSH_SPEED} m/s, got "
                             f"{speed:.3g} m/s")
        p = self.sim.require()
        vx, vy = planar_to_world(robot.heading(), (float(v[0]), float(v[1])))
        r = self.camera.ball_radius
        # rolling without slipping from the start: omega = z x v / r
        p.resetBaseVelocity(self.ball, [vx, vy, 0.0], [-vy / r, vx / r, 0.0])

    def goal_reached(self, ball: BallImage, centroid: tuple[float, float]) -> bool:
        """The ball is seen and ``centroid`` within goal_tolerance px of the goal."""
        return ball.visible and math.hypot(centroid[0] - GOAL[0],
                                           centroid[1] - GOAL[1]) <= self.goal_tolerance

    def reward(self, goal: bool, lost: bool) -> float:
        """1 on a goal frame, -lost_penalty on the frame the ball is lost, else 0."""
        return 1.0 if goal else (-self.lost_penalty if lost else 0.0)

    def terminated(self, goal: bool, lost: bool) -> bool:
        """Losing the ball ends the episode; so does the goal, if terminate_on_goal."""
        return (goal and self.terminate_on_goal) or lost
