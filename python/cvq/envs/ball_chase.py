"""cvq/BallChase-v0: the vision-guided ball-chasing robot of the paper's section 4.1.

Three parts, as in panda-gym: the simulator (:class:`cvq.envs.sim.Sim`), the robot
(:class:`DiffDriveRobot`: its body and motor model) and the task (:class:`BallChaseTask`: the
ball, the goal test, reward, termination and the random start), composed by
:class:`BallChaseEnv`.
"""
from __future__ import annotations

from typing import Any, SupportsFloat

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from cvq.envs.base import RobotEnv
from cvq.envs.camera import CameraModel
from cvq.envs import CAMERA_MODES, GOAL, OBSERVATION_MODES
from cvq.envs.collection import BallChaseCollection
from cvq.envs.rendering import RenderedCamera
from cvq.envs.robot import DiffDriveRobot
from cvq.envs.task import BallChaseTask, finite_float

__all__ = ["BallChaseEnv", "BallChaseTask", "DiffDriveRobot"]


class BallChaseEnv(RobotEnv):
    """
    ## Description

    The ball-chasing task of Takahashi, Takeda and Asada (1999), section 4.1, on pybullet. A
    two-wheeled differential-drive ("power wheeled steering") robot with two frictionless
    ball casters carries a camera tilted down 23.5 degrees. The learner sees only the
    centroid of the orange ball in the 256 x 220 camera image and sends two wheel torques; the
    goal is the ball at the image centre (128, 110), which is the ball about 0.5 m straight
    ahead. The robot's dynamics (masses, motor model, friction) are unknown to the learner.

    Camera geometry (see `cvq.envs.camera`): the paper's visual angles of 35 (horizontal) and 30
    (vertical) degrees are read as *half*-angles, because read as full angles a ball 3 m away
    could not be in view while a ball 0.5 m away is at the centre. The optical centre sits
    straight above the robot's centre at 0.327 m, the height at which the optical axis meets
    the centre of a ball (radius 0.11 m) 0.5 m ahead. Focal lengths are 182.8 px
    (horizontal) and 190.5 px (vertical), principal point (128, 110). A ball straight ahead
    is fully in view from 0.3 m (the closest placement allowed; centroid y = 156 px) out
    to 20 m (the far clipping plane; y = 30 px); pushed along by the robot it sits 0.24 m
    ahead, cut by the bottom edge (y = 169 px, still visible); at 3 m its centroid is at
    y = 43 px, its area 175 px, and it stays fully in view up to bearings of +-30 degrees.

    Dynamics: a camera frame every 1/30 s with 4 physics sub-steps of 1/120 s in between
    (one render per frame). Each wheel (radius 0.05 m, track 0.30 m) is driven by a DC motor
    under torque control (pybullet's default velocity motors are switched off):
    torque = 0.25 N m * action - (0.25 / 14) N m s * omega (back-EMF, as joint damping) minus
    0.01 N m of Coulomb friction, so the speed saturates at about 0.66 m/s straight ahead
    (3 m in about 5 s) with a time constant of about 4 frames (90 % of top speed after 10
    frames), and the robot spins in place at about 4.4 rad/s. The ball (0.43 kg) rolls with a little rolling friction and is pushed
    by the robot's body.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the torque of each wheel as a fraction of the stall torque.
    Values outside the box are clipped; NaN raises `ValueError`.

    | Num | Action                  | Min | Max |
    |-----|-------------------------|-----|-----|
    | 0   | left wheel torque ratio | -1  | 1   |
    | 1   | right wheel torque ratio| -1  | 1   |

    ## Observation Space

    `observation="centroid"` (default): `Box([0, 0], [256, 220], (2,), float32)`, the centroid
    of the ball region in the camera image found by colour segmentation, in pixels.

    | Num | Observation                  | Min | Max |
    |-----|------------------------------|-----|-----|
    | 0   | centroid x (to the right), px| 0   | 256 |
    | 1   | centroid y (down), px        | 0   | 220 |

    When the ball is not visible the observation repeats the last centroid seen in this
    episode (a tracker holding its last fix), or (0, 0) if the ball has not been seen since
    `reset`; `info["ball_visible"]` tells the two apart. A partly visible ball gives the
    centroid of its visible part.

    `observation="image"`: the camera image, `Box(0, 255, (220, 256, 3), uint8)`.
    `observation="both"`: `Dict(centroid=..., image=...)`.

    With `camera="render"` (default) every frame is rendered by pybullet's TinyRenderer and
    segmented by colour; for the centroid observation only the window of the frame that can
    hold the ball is rendered (from the camera model's prediction, with the full frame
    whenever the model predicts no window), which stays within a small fraction of a pixel of
    the full frame's centroid and area at a fraction of its cost (see `cvq.envs.rendering`).
    With `camera="analytic"` the centroid comes from the same camera model by projecting the
    ball (the closed-form ellipse of a sphere's image, pixel sampling where it crosses the
    border); no rendering at all. Where the ball is fully in view the two agree within 1 px.
    An image observation is always a whole rendered frame.

    ## Rewards

    1 on the frame the centroid comes within `goal_tolerance` pixels (Euclidean) of
    (128, 110) with the ball visible, and 0 otherwise; `-lost_penalty` (default 0) on the
    frame the ball leaves the image.

    ## Starting State

    The robot stands at the world origin facing +x. By default the ball is placed at a
    distance uniform in [0.8, 3.0] m from the robot's centre and a bearing uniform in
    [-35, 35] degrees, resampled until it is fully in view and its centroid is more than
    2 * `goal_tolerance` from the goal. `reset(options={"ball_distance": 3.0,
    "ball_bearing": 10.0})` places it exactly (metres from the robot's centre; degrees,
    positive to the robot's left); an option left out is sampled as above. Options that
    would put the ball where the camera cannot show it raise `ValueError` naming the option
    and the allowed range: a distance outside [0.3, 20] m (the robot's body, the camera's far
    plane), a bearing wider than `env.unwrapped.widest_bearing(distance)` (at the nearest
    start distance when the distance is drawn).

    ## Episode End

    Terminated when the goal is reached (`info["goal_reached"]`) or when no pixel of the
    ball is in the image (`info["ball_lost"]`). Truncated by `TimeLimit` after 400 frames
    (13.3 s; the paper plots 250). With `terminate_on_goal=False` the goal does not end the
    episode: a goal frame still pays 1 and sets `info["goal_reached"]`, but `terminated` stays
    False and the episode goes on (as a real robot exploring at random drives on through the
    goal; only losing the ball or the time limit then ends the episode).

    ## Info

    `centroid` (px, float64, as the observation), `ball_area` (pixels), `ball_visible`,
    `ball_lost`, `goal_reached`, `ball_position` (the ball's true (x forward, y left) in the
    robot frame, metres), `ball_world` (the ball's true world x, y, metres), `robot_pose`
    (world x, y in metres and yaw in radians).

    ## Arguments

    ```python
    import gymnasium as gym, cvq
    env = gym.make("cvq/BallChase-v0", camera="render", observation="centroid",
                   goal_tolerance=10.0, terminate_on_goal=True, render_mode="rgb_array")
    ```

    * `camera`: `"render"` or `"analytic"`.
    * `observation`: `"centroid"`, `"image"` or `"both"`.
    * `goal_tolerance`: goal radius in pixels (default 10, about +-7 cm in distance and
      +-3.5 degrees in bearing at 0.5 m).
    * `lost_penalty`: subtracted from the reward when the ball is lost (default 0).
    * `terminate_on_goal`: whether reaching the goal terminates the episode (default True;
      False: the goal is a rewarding state the episode passes through, see "Episode End").
    * `start_distance_range`, `start_bearing_range`: the random start, (0.8, 3.0) m
      (low at least 0.3 m, low <= high) and +-35 degrees (in [0, 180]).
    * `render_mode`: `"rgb_array"` (a 320 x 240 view from behind the robot with the camera
      image inset top right) or `"human"` (pybullet GUI following the robot from the same
      place, paced at `render_fps` = 30). The GUI needs an X display: without `DISPLAY` (on
      Linux) a `"human"` env warns and runs without a window (its observations are the same,
      and `gymnasium.utils.env_checker.check_env` passes on a headless machine); run under
      `xvfb-run` to see it there. pybullet allows one GUI per process, so a second `"human"`
      env opened while the first is alive also warns and runs without a window.

    A wrong argument, option or action raises `TypeError` (not a number) or `ValueError`
    (out of range, NaN, infinite) naming it.

    ## Offline data

    `env.unwrapped.collection()` is the env's recommended collection for offline replay, a
    `cvq.envs.collection.BallChaseCollection`, which `cvq.data.collect(env, ...)` follows unless
    given another: held representative actions, collection episodes that go on through the goal,
    a fifth of them starting at the goal with the robot at rest, the others at 0.35-3 m. The env
    is left as it was; its own episodes (evaluation) are unchanged.

    During an episode, `env.unwrapped.place_ball(distance, bearing)` moves the ball (at
    rest) relative to the robot, `env.unwrapped.push_ball((vx, vy))` sets its velocity
    (robot frame, m/s, rolling; at most 30 m/s), and `env.unwrapped.camera_image()` returns
    the robot's camera image.

    ## Version History

    * v0: initial version.
    """

    GOAL = GOAL

    def __init__(
        self,
        render_mode: str | None = None,
        camera: str = "render",
        observation: str = "centroid",
        goal_tolerance: float = 10.0,
        lost_penalty: float = 0.0,
        start_distance_range: tuple[float, float] = (0.8, 3.0),
        start_bearing_range: float = 35.0,
        terminate_on_goal: bool = True,
    ) -> None:
        if camera not in CAMERA_MODES:
            raise ValueError(f"camera must be one of {CAMERA_MODES}, got {camera!r}")
        if observation not in OBSERVATION_MODES:
            raise ValueError(f"observation must be one of {OBSERVATION_MODES}, got {observation!r}")
        self._check_render_mode(render_mode)
        self.render_mode = render_mode
        self.camera_mode = camera
        self.observation_mode = observation
        self.camera = CameraModel()
        cam = self.camera

        centroid_space = spaces.Box(np.array([0.0, 0.0], dtype=np.float32),
                                    np.array([cam.width, cam.height], dtype=np.float32),
                                    dtype=np.float32)
        image_space = spaces.Box(0, 255, (cam.height, cam.width, 3), dtype=np.uint8)
        if observation == "centroid":
            self.observation_space: spaces.Space[Any] = centroid_space
        elif observation == "image":
            self.observation_space = image_space
        else:
            self.observation_space = spaces.Dict({"centroid": centroid_space, "image": image_space})
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

        # the task checks its arguments before the simulator starts
        self.task = BallChaseTask(cam, goal_tolerance=goal_tolerance, lost_penalty=lost_penalty,
                                  start_distance_range=start_distance_range,
                                  start_bearing_range=start_bearing_range,
                                  terminate_on_goal=terminate_on_goal)
        self._open_scene(render_mode, self.task.load)
        self.task.rest(self.robot)

        self._renderer = RenderedCamera(self.sim, cam, self.task.BALL_ASSET)
        # the centroid observation renders only the window that can hold the ball; False
        # renders every frame whole (the tests' and the benchmark's reference). Images and the
        # GUI always get whole frames.
        self._windowed = render_mode != "human"
        self._last_centroid = (0.0, 0.0)
        # RGBA camera image of the current frame, as pybullet returned it: the RGB copy is
        # made only when someone asks, it costs a fifth of a millisecond
        self._image: NDArray[np.uint8] | None = None
        self._last_render_time = 0.0

    # ------------------------------------------------------------------ settings
    @property
    def goal_tolerance(self) -> float:
        return self.task.goal_tolerance

    @property
    def lost_penalty(self) -> float:
        return self.task.lost_penalty

    @property
    def terminate_on_goal(self) -> bool:
        return self.task.terminate_on_goal

    @property
    def start_distance_range(self) -> tuple[float, float]:
        return self.task.start_distance_range

    @property
    def start_bearing_range(self) -> float:
        return self.task.start_bearing_range

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        opts = self._reset_options(seed, options, ("ball_distance", "ball_bearing"))
        distance = opts.get("ball_distance")
        bearing = opts.get("ball_bearing")
        if distance is not None:
            distance = self.task.check_distance("options['ball_distance']", distance)
        if bearing is not None:
            bearing = finite_float("options['ball_bearing']", bearing)
        self.task.check_start(distance, bearing)
        distance, bearing = self.task.sample_start(self.np_random, distance, bearing)
        self.sim.restore()
        self._last_centroid = (0.0, 0.0)
        self.place_ball(distance, bearing)
        return self._frame()

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self._drive(action)
        obs, info = self._frame()
        goal, lost = info["goal_reached"], info["ball_lost"]
        return obs, self.task.reward(goal, lost), self.task.terminated(goal, lost), False, info

    # ------------------------------------------------------------------ extras
    def collection(self) -> BallChaseCollection:
        """The recommended collection of offline data on this env (see "Offline data")."""
        return BallChaseCollection()

    def place_ball(self, distance: float, bearing: float) -> None:
        """Put the ball at rest ``distance`` m from the robot's centre, ``bearing`` degrees
        to its left (negative: right)."""
        distance = self.task.check_distance("distance", distance)
        bearing = finite_float("bearing", bearing)
        self.sim.require()
        self.task.place_ball(self.robot, distance, bearing)
        self._image = None

    def push_ball(self, velocity_xy: Any) -> None:
        """Set the ball rolling with velocity ``(vx, vy)`` m/s in the robot frame
        (x forward, y left), at most ``BallChaseTask.MAX_PUSH_SPEED`` m/s."""
        self.task.push_ball(self.robot, velocity_xy)

    def widest_bearing(self, distance: float) -> float:
        """The widest bearing (degrees, to the left) at which ``reset(options={"ball_distance":
        distance, "ball_bearing": ...})`` shows the ball at least in part; a wider one is
        refused."""
        return self.task.widest_bearing(distance)

    def ball_in_robot_frame(self) -> tuple[float, float, float]:
        """The ball centre in the robot frame (x forward, y left, z up from the floor), m."""
        self.sim.require()
        return self._poses()[0]

    # ------------------------------------------------------------------ internals
    def _observe(self) -> tuple[Any, dict[str, Any]]:
        ball_robot, robot_pose, ball_pose = self._poses()
        # a whole frame whenever an image is asked for; the rendered centroid alone needs only
        # the ball's window (cvq.envs.rendering), and camera_image() renders on demand
        self._image = None
        if self.camera_mode == "render":
            self._renderer.windowed = self._windowed and self.observation_mode == "centroid"
            ball, self._image = self._renderer.observe(self._camera_view(), ball_robot,
                                                       ball_pose)
        else:
            ball = self.camera.project_ball(ball_robot)
            if self.observation_mode != "centroid":
                self._image = self._render_camera()
        if ball.visible:
            self._last_centroid = ball.centroid
        cx, cy = self._last_centroid
        goal = self.task.goal_reached(ball, self._last_centroid)
        centroid = np.array([min(max(cx, 0.0), self.camera.width),
                             min(max(cy, 0.0), self.camera.height)], dtype=np.float32)
        info = {
            "centroid": centroid.astype(np.float64),
            "ball_area": ball.area,
            "ball_visible": ball.visible,
            "ball_lost": not ball.visible,
            "goal_reached": goal,
            "ball_position": np.array(ball_robot[:2]),
            "ball_world": np.array(ball_pose[0][:2]),
            "robot_pose": np.array(robot_pose),
        }
        if self.observation_mode == "centroid":
            return centroid, info
        assert self._image is not None
        if self.observation_mode == "image":
            return self._image[..., :3].copy(), info
        return {"centroid": centroid, "image": self._image[..., :3].copy()}, info
