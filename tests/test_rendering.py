"""Tests of the rendered camera's ball stage (cvq.envs.rendering): the ball alone, in a client
of its own, renders the scene's ball pixels bit for bit, windows and whole frames."""
from __future__ import annotations

import numpy as np
import pytest

from cvq.envs import IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import segment_ball
from test_env import _pose

WIDTH, HEIGHT = IMAGE_SIZE


def ball_mask(rgba: np.ndarray) -> np.ndarray:
    """segment_ball's colour rule, literally, pixel by pixel."""
    r, g, b = (rgba[..., k].astype(np.int64) for k in range(3))
    return (r >= 40) & (5 * g <= 4 * r) & (20 * b <= 7 * r) & (5 * g >= r)


def ball_pose(env: BallChaseEnv):
    return env.sim.base_pose(env.task.ball)


def assert_same_ball(scene: np.ndarray, stage: np.ndarray) -> int:
    """The stage's image holds the scene's ball pixels, in the same places and colours, and
    nothing else (every pixel of the stage's ball is ball by the colour rule); returns the
    number of ball pixels."""
    mask = ball_mask(scene)
    np.testing.assert_array_equal(ball_mask(stage), mask)
    np.testing.assert_array_equal(stage[mask], scene[mask])
    assert (stage[~mask] == 255).all()  # the clear colour: no other body on the stage
    return int(mask.sum())


@pytest.fixture(scope="module")
def env() -> BallChaseEnv:
    e = BallChaseEnv(camera="analytic")  # drives without rendering; renders on demand
    yield e
    e.close()


def test_stage_renders_the_scene_ball_pixels_on_600_poses(env: BallChaseEnv) -> None:
    """Whole frames and the ball's windows, at seeded poses from touching the robot to 20 m,
    partly or wholly out of view, rolling: the floor and the robot never change a ball pixel."""
    rng = np.random.default_rng(1016)
    renderer, camera = env._renderer, env.camera
    seen = windows = 0
    for _ in range(600):
        _pose(env, rng)
        view, pose = env._camera_view(), ball_pose(env)
        image = renderer._image_of_the_ball(pose)
        scene = renderer.frame(view).copy()
        stage = image(WIDTH, HEIGHT, view, renderer.projection).copy()
        n = assert_same_ball(scene, stage)
        assert segment_ball(scene).area == n  # the literal rule is segment_ball's
        seen += n > 0
        w = camera.ball_window(env.ball_in_robot_frame(), renderer.MARGIN)
        if w is not None:
            projection = camera.window_projection(w)
            assert_same_ball(env.sim.image(w.width, w.height, view, projection).copy(),
                             image(w.width, w.height, view, projection))
            windows += 1
    assert seen > 350 and windows > 350, (seen, windows)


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


def test_scene_windows_give_the_same_episodes() -> None:
    """``ball_alone = False`` (cvq 0.3.0's windows of the whole scene, the benchmark's before)
    gives the same observations and infos along seeded episodes with pushes."""
    envs = [BallChaseEnv(), BallChaseEnv()]
    envs[1]._renderer.ball_alone = False
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (120, 2)).astype(np.float32)
    seqs = []
    for e in envs:
        e.reset(seed=5)
        seq = []
        for t, a in enumerate(actions):
            if t % 40 == 20:
                e.push_ball([1.5, -1.0])
            obs, reward, term, _, info = e.step(a)
            seq.append((obs.tobytes(), info["ball_area"], info["ball_visible"], reward))
            if term:
                e.reset()
        seqs.append(seq)
    assert seqs[0] == seqs[1]
    assert envs[0]._renderer._stage is not None and envs[1]._renderer._stage is None
    for e in envs:
        assert e._renderer.counts["window"] > 60, e._renderer.counts
        e.close()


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


def test_no_ball_pixel_where_the_model_sees_none(env: BallChaseEnv) -> None:
    """pybullet's sphere is inscribed in the ball: on 2,000 seeded poses (in view, cut by the
    border, beside, behind the camera, beside it at its plane, from touching the robot to
    20 m), every rendered ball pixel is a pixel of the sphere; and where the renderer skips
    the whole frame ("out of sight", "empty window") the whole frame, of the stage and of the
    scene, holds no ball pixel."""
    rng = np.random.default_rng(2016)
    renderer, camera = env._renderer, env.camera
    renderer.counts.clear()
    skipped = 0
    for k in range(2000):
        if k % 2:
            _pose(env, rng)
        else:  # anywhere around the robot
            env.reset(seed=int(rng.integers(1 << 30)))
            for _ in range(int(rng.integers(0, 4))):
                env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            env.place_ball(float(np.exp(rng.uniform(np.log(0.3), np.log(20.0)))),
                           rng.uniform(-180, 180))
        view, pose, ball = env._camera_view(), ball_pose(env), env.ball_in_robot_frame()
        stage = renderer._image_of_the_ball(pose)(WIDTH, HEIGHT, view, renderer.projection)
        mask = ball_mask(stage)
        assert not (mask & ~sphere_mask(camera, ball)).any(), (k, ball)
        before = renderer.counts.copy()
        seen, _ = renderer.observe(view, ball, pose)
        reason, = (renderer.counts - before).keys()
        if reason in ("out of sight", "empty window"):
            skipped += 1
            assert not mask.any(), (k, reason, ball)
            scene = renderer.frame(view)
            assert not ball_mask(scene).any() and seen == segment_ball(scene), (k, reason)
    counts = renderer.counts
    assert counts["out of sight"] > 500 and skipped == counts["out of sight"] + \
        counts["empty window"], counts
    # windows predicted (the guard sends some of them to the whole frame: "outline")
    assert counts["window"] + counts["outline"] > 500 and counts["window (cut)"] > 100, counts
