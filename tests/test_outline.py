"""Tests of the outline guard of the windowed observation (cvq._core.Camera.outline_clearance,
RenderedCamera.OUTLINE_TOLERANCE): at the poses where TinyRenderer's whole frame, or the ball's
window, changes a pixel of the ball's outline, found by bisecting a sideways shift of the ball,
the model must see a pixel on the outline, and the observation must be the whole frame's."""
from __future__ import annotations

import numpy as np
import pytest

from cvq.envs import IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import segment_ball, segment_window
from test_env import _pose
from test_rendering import ball_mask

WIDTH, HEIGHT = IMAGE_SIZE


@pytest.fixture(scope="module")
def env() -> BallChaseEnv:
    e = BallChaseEnv(camera="analytic")
    yield e
    e.close()


def _place(env: BallChaseEnv, position, orientation) -> None:
    env.sim.require().resetBasePositionAndOrientation(env.task.ball, list(position),
                                                      list(orientation))


def _mask(env: BallChaseEnv, kind: str) -> np.ndarray:
    """The ball pixels of the whole frame, or of the ball's window placed in the frame."""
    r = env._renderer
    image = r._image_of_the_ball(env.sim.base_pose(env.task.ball))
    if kind == "whole":
        return ball_mask(image(WIDTH, HEIGHT, env._camera_view(), r.projection))
    w = env.camera.ball_window(env.ball_in_robot_frame(), r.MARGIN)
    mask = np.zeros((HEIGHT, WIDTH), bool)
    if w is not None:
        rgba = image(w.width, w.height, env._camera_view(), env.camera.window_projection(w))
        mask[w.y0:w.y0 + w.height, w.x0:w.x0 + w.width] = ball_mask(rgba)
    return mask


def _straddle_a_flip(env: BallChaseEnv, rng: np.random.Generator, kind: str):
    """Two poses of the ball, a sideways shift of about 1e-12 m apart, whose ``kind`` of
    rendering ("whole" frame or "window") differs on the ball's outline; None if this pose
    shows too little of the ball. Balls cut by the image border are kept."""
    _pose(env, rng, far=3.0)
    position, orientation = env.sim.base_pose(env.task.ball)
    if _mask(env, "whole").sum() < 20:
        return None
    view = np.asarray(env._camera_view()).reshape(4, 4)  # column-major: rows are columns
    right = view[:, 0][:3]  # the camera's x axis in world coordinates (row 0 of R)
    depth = -(view.T @ np.append(position, 1.0))[2]
    step = 0.3 * depth / env.camera.fx  # about 0.3 px
    at = lambda s: (np.asarray(position) + s * right, orientation)  # noqa: E731
    lo, hi = 0.0, step
    _place(env, *at(lo))
    before = _mask(env, kind)
    for _ in range(20):  # walk until a pixel changes
        _place(env, *at(hi))
        if not np.array_equal(_mask(env, kind), before):
            break
        lo, hi = hi, hi + step
    else:
        return None
    for _ in range(60):  # bisect down to neighbouring float64 shifts
        mid = (lo + hi) / 2
        if mid in (lo, hi):
            break
        _place(env, *at(mid))
        if np.array_equal(_mask(env, kind), before):
            lo = mid
        else:
            hi = mid
    return at(lo), at(hi)


def _observations(env: BallChaseEnv, pose):
    """(the env's observation, the unguarded window's, the whole frame's segmentation) with
    the ball at ``pose``."""
    _place(env, *pose)
    r = env._renderer
    view, ball_robot = env._camera_view(), env.ball_in_robot_frame()
    guarded, _ = r.observe(view, ball_robot, env.sim.base_pose(env.task.ball))
    window = env.camera.ball_window(ball_robot, r.MARGIN)
    image = r._image_of_the_ball(env.sim.base_pose(env.task.ball))
    rgba = image(window.width, window.height, view, env.camera.window_projection(window))
    unguarded, _ = segment_window(rgba, window, IMAGE_SIZE)
    full = segment_ball(image(WIDTH, HEIGHT, view, r.projection))
    return guarded, unguarded, full


@pytest.mark.parametrize("kind", ["whole", "window"])
def test_every_outline_flip_is_seen_by_the_model(env: BallChaseEnv, kind: str) -> None:
    """At 12 seeded outline flips of the whole frame, and 12 of the ball's window (distances
    0.3-3 m, balls cut by the border included), the model's clearance is below the tolerance
    on both sides, so the env renders the whole frame there, and its observation is the whole
    frame's. Without the guard the window gives another area on at least one of those poses
    (the test can tell)."""
    rng = np.random.default_rng(1616 if kind == "whole" else 1617)
    r = env._renderer
    flips = unguarded_differ = 0
    while flips < 12:
        pair = _straddle_a_flip(env, rng, kind)
        if pair is None:
            continue
        flips += 1
        for pose in pair:
            _place(env, *pose)
            c = env.camera.outline_clearance(env._camera_view(),
                                             env.sim.base_pose(env.task.ball),
                                             r.OUTLINE_TOLERANCE)
            assert c is not None and c < r.OUTLINE_TOLERANCE, (pose, c)
            guarded, unguarded, full = _observations(env, pose)
            assert guarded == full
            unguarded_differ += unguarded != full
    assert unguarded_differ >= 1, "no flip where the unguarded window differs: the test is blind"


def test_clearance_checks_its_arguments(env: BallChaseEnv) -> None:
    view = env._camera_view()
    pose = env.sim.base_pose(env.task.ball)
    core = env.camera.core
    for bad in (0.0, -1e-3, 2.0, float("nan")):
        with pytest.raises(ValueError, match="within"):
            core.outline_clearance(view, pose[0], pose[1], bad)
    with pytest.raises(ValueError, match="view"):
        core.outline_clearance([float("nan")] * 16, pose[0], pose[1], 1e-3)
    with pytest.raises(ValueError, match="ball_orientation"):
        core.outline_clearance(view, pose[0], (0.0, 0.0, 0.0, 0.0), 1e-3)
    with pytest.raises(ValueError, match="ball_position"):
        core.outline_clearance(view, (float("nan"), 0.0, 0.1), pose[1], 1e-3)
    with pytest.raises(ValueError, match="view"):
        core.outline_clearance(view[:15], pose[0], pose[1], 1e-3)
    # the ball behind the camera: the model cannot tell
    behind = np.asarray(view).reshape(4, 4).T  # world -> eye
    eye_to_world = np.linalg.inv(behind)
    point = eye_to_world @ np.array([0.0, 0.0, 1.0, 1.0])  # 1 m behind the camera
    assert core.outline_clearance(view, point[:3], pose[1], 1e-3) is None
    # the camera and the ball 40 m farther out in x: the same image, less clearance (float32
    # rounds their translations more coarsely)
    moved = np.asarray(view).reshape(4, 4).T.copy()
    moved[:3, 3] -= moved[:3, :3] @ np.array([40.0, 0.0, 0.0])
    out = np.asarray(pose[0]) + np.array([40.0, 0.0, 0.0])
    near = core.outline_clearance(view, pose[0], pose[1], 0.5)
    far = core.outline_clearance(list(moved.T.ravel()), out, pose[1], 0.5)
    assert near is not None and far is not None and far < near - 1e-4, (near, far)
