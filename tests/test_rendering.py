"""Tests of the rendered camera (cvq.envs.rendering): the observation, the ball's window
rendered on its stage, stays within ``CENTROID_TOL`` px of the whole frame's centroid and
``AREA_TOL`` px of its area, and the stage holds the ball alone."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cvq.envs import GOAL, IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import BallImage, segment_ball
from cvq.envs.rendering import Tally

WIDTH, HEIGHT = IMAGE_SIZE
#: how far the observation may stray from the whole frame's segmentation: TinyRenderer's
#: float32 rounding may flip a pixel on the ball's outline in the window and not in the frame
CENTROID_TOL = 0.05
AREA_TOL = 2.0


def ball_mask(rgba: np.ndarray) -> np.ndarray:
    """segment_ball's colour rule, literally, pixel by pixel."""
    r, g, b = (rgba[..., k].astype(np.int64) for k in range(3))
    return (r >= 40) & (5 * g <= 4 * r) & (20 * b <= 7 * r) & (5 * g >= r)


def ball_pose(env: BallChaseEnv):
    return env.sim.base_pose(env.task.ball)


def random_pose(env: BallChaseEnv, rng: np.random.Generator) -> None:
    """A seeded random pose: a few frames of random driving (the body pitching), then the
    ball placed log-uniformly from touching the robot (0.3 m) to the far plane (20 m), at a
    bearing that may put it partly or wholly out of view, and sometimes set rolling."""
    env.reset(seed=int(rng.integers(1 << 30)))
    for _ in range(int(rng.integers(0, 8))):
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    env.place_ball(math.exp(rng.uniform(math.log(0.3), math.log(20.0))), rng.uniform(-60, 60))
    if rng.uniform() < 0.3:
        env.push_ball(rng.uniform(-2, 2, 2))
        for _ in range(int(rng.integers(1, 6))):
            env.step(np.zeros(2, np.float32))


def assert_close_to_the_frame(seen: BallImage, whole: BallImage, where: object) -> None:
    """The observation ``seen`` against the whole frame's segmentation ``whole``."""
    assert abs(seen.area - whole.area) <= AREA_TOL, (where, seen, whole)
    if seen.visible and whole.visible:
        assert math.dist(seen.centroid, whole.centroid) <= CENTROID_TOL, (where, seen, whole)
    else:  # a sliver of at most AREA_TOL pixels, seen in one and not the other
        assert max(seen.area, whole.area) <= AREA_TOL, (where, seen, whole)


@pytest.fixture(scope="module")
def env() -> BallChaseEnv:
    e = BallChaseEnv(camera="analytic")  # drives without rendering; renders on demand
    yield e
    e.close()


@pytest.mark.slow
def test_observation_is_the_whole_frame_on_400_poses(env: BallChaseEnv) -> None:
    """Seeded poses from touching the robot to 20 m, rolling, partly or wholly out of view:
    the observation is the whole frame's within the tolerances, and windows made it."""
    rng = np.random.default_rng(26)
    renderer = env._renderer
    renderer.tally = Tally()
    cut = 0
    for k in range(400):
        random_pose(env, rng)
        view = env._camera_view()
        seen, _ = renderer.observe(view, env.ball_in_robot_frame(), ball_pose(env))
        whole = segment_ball(renderer.frame(view))
        assert_close_to_the_frame(seen, whole, k)
        cut += whole.visible and not whole.fully_in_view
    tally = renderer.tally
    assert tally.windows > 250 and tally.unseen > 50 and cut > 30, (tally, cut)
    assert tally.windows + tally.whole_frames + tally.unseen == 400


def chase(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Wheel torques that steer the ball's centroid towards the goal, with some noise."""
    forward = np.clip((GOAL[1] - obs[1]) / 40.0, -0.6, 1.0)
    turn = np.clip((GOAL[0] - obs[0]) / 40.0, -0.5, 0.5)
    a = np.array([forward - turn, forward + turn]) + rng.normal(0.0, 0.2, 2)
    return np.clip(a, -1.0, 1.0).astype(np.float32)


@pytest.mark.slow
def test_observation_is_the_whole_frame_along_episodes() -> None:
    """Seeded episodes that chase the ball, with pushes, to the goal: at every frame the
    observation and ``info["ball_area"]`` are the whole frame's within the tolerances."""
    env = BallChaseEnv()
    rng = np.random.default_rng(2026)
    goals = frames = 0
    for episode in range(5):
        obs, info = env.reset(seed=int(rng.integers(1 << 30)))
        pushes = set(rng.integers(5, 60, 2).tolist())
        for t in range(120):
            if t in pushes:
                env.push_ball(rng.uniform(-1.0, 1.0, 2))
            obs, _, term, trunc, info = env.step(chase(obs, rng))
            whole = segment_ball(env._renderer.frame(env._camera_view()))
            seen = BallImage(tuple(obs), info["ball_area"], info["ball_visible"], False)
            assert_close_to_the_frame(seen, whole, (episode, t))
            frames += 1
            if term or trunc:
                goals += info["goal_reached"]
                break
    assert goals >= 3 and env._renderer.tally.windows > 0.8 * frames, \
        (goals, frames, env._renderer.tally)
    env.close()


def test_a_window_missing_part_of_the_ball_falls_back_to_the_whole_frame(
        env: BallChaseEnv, monkeypatch: pytest.MonkeyPatch) -> None:
    """A window with a ball pixel on an inner edge (here: made too small) is not trusted: the
    stage's whole frame is rendered instead."""
    env.reset(seed=0, options={"ball_distance": 1.0, "ball_bearing": 5.0})
    renderer, camera = env._renderer, env.camera
    true_window = camera.ball_window

    def shrunk(self, ball_robot, margin=2.0):
        w = true_window(ball_robot, margin)
        return w._replace(x0=w.x0 + 6, width=w.width - 12)

    monkeypatch.setattr(type(camera), "ball_window", shrunk)
    renderer.tally = Tally()
    view = env._camera_view()
    seen, _ = renderer.observe(view, env.ball_in_robot_frame(), ball_pose(env))
    assert renderer.tally == Tally(whole_frames=1)
    whole = segment_ball(renderer.frame(view))
    assert whole.visible and seen.area == whole.area and seen.centroid == whole.centroid


def test_the_robot_is_never_in_view() -> None:
    """With the floor and the ball made invisible, the camera sees nothing of the robot that
    carries it, driven hard (pitching, wheels turning, reversing) from seeded starts."""
    env = BallChaseEnv(camera="analytic")
    p = env.sim.require()
    for body in (env.task.ball, 0):
        assert p.getBodyInfo(body)[1] in (b"cvq_ball", b"cvq_floor")
        for shape in p.getVisualShapeData(body):
            p.changeVisualShape(body, shape[1], rgbaColor=[*shape[7][:3], 0.0])
    rng = np.random.default_rng(7)
    for episode in range(6):
        env.reset(seed=episode)
        for t in range(60):
            env.step(rng.choice([-1.0, 1.0], 2).astype(np.float32) if t % 20 < 10
                     else rng.uniform(-1, 1, 2).astype(np.float32))
            if t % 6 == 0:
                assert (env.camera_image() == 255).all(), (episode, t)
    env.close()


def test_the_stage_opens_on_first_use_and_closes_with_the_env() -> None:
    env = BallChaseEnv()
    assert env._renderer._stage is None  # made, not yet observed
    env.reset(seed=0)
    stage = env._renderer._stage
    assert stage is not None and stage.sim.client is not None
    env.close()
    assert env._renderer._stage is None and stage.sim.client is None
    env.close()  # twice is fine
    image_env = BallChaseEnv(observation="image")
    image_env.reset(seed=0)
    image_env.step(np.zeros(2, np.float32))
    assert image_env._renderer._stage is None  # whole frames of the scene only
    image_env.close()


def sphere_mask(camera, ball_robot) -> np.ndarray:
    """The pixels whose central ray meets the ball's sphere, literally (float64)."""
    c = camera.robot_to_camera(np.asarray(ball_robot, float))
    u = (np.arange(WIDTH) + 0.5 - camera.cx) / camera.fx
    v = (np.arange(HEIGHT) + 0.5 - camera.cy) / camera.fy
    d = np.stack(np.broadcast_arrays(u[None, :], v[:, None], 1.0), axis=-1)
    dot = d @ c
    return (dot > 0) & (dot ** 2 >= (c @ c - camera.ball_radius ** 2) * (d * d).sum(-1))


@pytest.mark.slow
def test_no_ball_pixel_where_the_model_sees_none(env: BallChaseEnv) -> None:
    """pybullet's sphere is inscribed in the ball: on 2,000 seeded poses (in view, cut by the
    border, beside, behind the camera, beside it at its plane, from touching the robot to
    20 m), every rendered ball pixel is a pixel of the sphere; and where the camera model
    proves the ball out of sight (no frame rendered) the scene's whole frame holds no ball
    pixel."""
    rng = np.random.default_rng(2016)
    renderer, camera = env._renderer, env.camera
    unseen = 0
    for k in range(2000):
        if k % 2:
            random_pose(env, rng)
        else:  # anywhere around the robot
            env.reset(seed=int(rng.integers(1 << 30)))
            for _ in range(int(rng.integers(0, 4))):
                env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            env.place_ball(float(np.exp(rng.uniform(np.log(0.3), np.log(20.0)))),
                           rng.uniform(-180, 180))
        view, pose, ball = env._camera_view(), ball_pose(env), env.ball_in_robot_frame()
        stage = renderer._stage_at(pose)(WIDTH, HEIGHT, view, renderer.projection)
        mask = ball_mask(stage)
        assert not (mask & ~sphere_mask(camera, ball)).any(), (k, ball)
        if camera.ball_window(ball, renderer.MARGIN) is None \
                and camera.ball_out_of_sight(ball, renderer.MARGIN):
            assert not mask.any() and not ball_mask(renderer.frame(view)).any(), (k, ball)
            unseen += 1
    assert unseen > 500, unseen
