"""The rendered observation is the whole frame's, through the ball's window.

These six tests stand apart, unchanged from where they were, because they test the window
rules of the outline guard, which goes: the lead replaces them at the merge."""
from __future__ import annotations

import math

import numpy as np
import pytest

from chase import make
from cvq.envs import IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import BallImage, segment_ball, segment_window

pytestmark = pytest.mark.slow  # pixel sweeps


def test_rendered_centroid_is_the_observation(render_env: BallChaseEnv) -> None:
    obs, info = render_env.reset(seed=11)
    ana = render_env.camera.project_ball(render_env.ball_in_robot_frame())
    assert math.dist(obs, ana.centroid) < 1.0
    np.testing.assert_array_equal(np.float32(segment_ball(render_env.camera_image()).centroid), obs)


def _pose(env: BallChaseEnv, rng: np.random.Generator, far: float = 20.0) -> None:
    """A seeded random pose: a few frames of random driving (the body pitching), then the
    ball placed log-uniformly from touching the robot to ``far`` m, at a bearing that may put
    it partly or wholly out of view, and sometimes set rolling."""
    env.reset(seed=int(rng.integers(1 << 30)))
    for _ in range(int(rng.integers(0, 8))):
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    env.place_ball(math.exp(rng.uniform(math.log(0.3), math.log(far))), rng.uniform(-60, 60))
    if rng.uniform() < 0.3:
        env.push_ball(rng.uniform(-2, 2, 2))
        for _ in range(int(rng.integers(1, 6))):
            env.step(np.zeros(2, np.float32))


def _window_and_full(env: BallChaseEnv) -> tuple[BallImage, BallImage, np.ndarray]:
    """The renderer's observation at the current pose and the segmentation of the full frame
    (with the full RGBA frame)."""
    view, ball = env._camera_view(), env.ball_in_robot_frame()
    windowed, _ = env._renderer.observe(view, ball, env.sim.base_pose(env.task.ball))
    full = env._renderer.frame(view).copy()
    return windowed, segment_ball(full), full


def test_window_equals_full_frame_on_1000_poses(analytic_env: BallChaseEnv,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """The centroid, area, visibility and fully_in_view of the windowed observation are the
    full frame's, bit for bit, and the window's pixels are the full frame's crop (TinyRenderer
    computes in float32, so a shade may differ by one unit; the ball's pixels do not move).
    The window's own rules, without the outline guard (tests/test_outline.py tests it): every
    window the model predicts is rendered."""
    env = analytic_env  # drives without rendering; its renderer renders on demand
    monkeypatch.setattr(env._renderer, "guard", False)
    rng = np.random.default_rng(16)
    renderer = env._renderer
    renderer.windowed = True
    renderer.counts.clear()
    for _ in range(1000):
        _pose(env, rng)
        windowed, full, rgba = _window_and_full(env)
        assert windowed == full
        w = env.camera.ball_window(env.ball_in_robot_frame(), renderer.MARGIN)
        if w is not None and rng.uniform() < 0.2:  # the pixels themselves, on a fifth
            crop = env.sim.image(w.width, w.height, env._camera_view(),
                                 env.camera.window_projection(w))
            ref = rgba[w.y0:w.y0 + w.height, w.x0:w.x0 + w.width]
            assert np.abs(crop.astype(int) - ref).max() <= 1
            assert segment_window(crop, w, IMAGE_SIZE) == segment_window(ref, w, IMAGE_SIZE)
    counts = renderer.counts
    # the windows did the work, balls cut by the border included; no frame at all where the
    # model proves the ball out of sight (a third of the poses put it out of view), whole
    # frames where it cannot tell or a pixel lies within the rounding of the outline (how rarely:
    # tests/test_outline.py and bench/env.py)
    assert counts["window"] > 400 and counts["window (cut)"] > 100, counts
    assert counts["window"] + counts["window (cut)"] + counts["unpredicted"] + counts["outline"] \
        + counts["empty window"] + counts["out of sight"] == 1000, counts


@pytest.mark.parametrize("distance", [0.3, 0.4, 0.5, 0.8, 1.5, 3.0, 6.0, 12.0, 20.0])
def test_window_at_every_distance(analytic_env: BallChaseEnv, distance: float,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """From the nearest placement (0.3 m) through the goal (0.5 m) to the far limit (20 m),
    straight ahead and towards both sides and corners, partly out of view included: the
    window is used and gives the full frame's numbers (the window's rules, unguarded)."""
    env = analytic_env
    monkeypatch.setattr(env._renderer, "guard", False)
    env.reset(seed=0)
    renderer = env._renderer
    renderer.counts.clear()
    limit = env.widest_bearing(distance)
    for fraction in (0.0, 0.5, -0.9, 0.97, -0.99, 0.999):
        env.place_ball(distance, fraction * limit)
        windowed, full, _ = _window_and_full(env)
        assert windowed == full, (distance, fraction, full)
        # at the very edge the renderer's polygon may leave no pixel of the sliver
        assert full.visible or abs(fraction) > 0.9, (distance, fraction, full)
    assert renderer.counts["window"] + renderer.counts["window (cut)"] >= 3, renderer.counts


def test_window_of_a_ball_partly_out_of_view(analytic_env: BallChaseEnv,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    env = analytic_env
    monkeypatch.setattr(env._renderer, "guard", False)  # the window's rules for cut balls
    env.reset(seed=0)
    renderer = env._renderer
    for distance, bearing in [(1.0, 34.0), (2.0, -31.0), (0.3, 50.0), (0.5, -47.0)]:
        renderer.counts.clear()
        env.place_ball(distance, bearing)
        windowed, full, _ = _window_and_full(env)
        assert full.visible and not full.fully_in_view, (distance, bearing)
        assert windowed == full
        assert renderer.counts == {"window (cut)": 1}, renderer.counts
    # pushed along by the robot the ball is cut by the bottom edge
    env.reset(seed=0, options={"ball_distance": 0.6, "ball_bearing": 0.0})
    for _ in range(40):
        env.step(np.ones(2, np.float32))
    windowed, full, _ = _window_and_full(env)
    assert windowed == full and full.visible and not full.fully_in_view
    assert env.ball_in_robot_frame()[0] < 0.3


def test_window_falls_back_to_the_full_frame(analytic_env: BallChaseEnv,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A window that misses part of the ball (here: made too small) is caught by its edges,
    and the whole frame is rendered instead. (A window with no ball pixel is trusted: it holds
    the ellipse, inside which pybullet's sphere images; test_rendering.py checks that.)"""
    env = analytic_env
    env.reset(seed=0, options={"ball_distance": 1.0, "ball_bearing": 5.0})
    renderer = env._renderer
    monkeypatch.setattr(renderer, "guard", False)  # the edges' rule, not the outline's
    true_window = env.camera.ball_window

    def shrunk(ball_robot, margin=2.0):
        w = true_window(ball_robot, margin)
        return w._replace(x0=w.x0 + 6, width=w.width - 12)

    for rule, reason in [(shrunk, "edge")]:
        monkeypatch.setattr(type(env.camera), "ball_window",
                            lambda self, b, m=2.0, rule=rule: rule(b, m))
        renderer.counts.clear()
        windowed, full, _ = _window_and_full(env)
        assert windowed == full and full.visible
        assert renderer.counts == {reason: 1}, renderer.counts
    monkeypatch.undo()
    renderer.windowed = False
    renderer.counts.clear()
    assert _window_and_full(env)[0] == _window_and_full(env)[1]
    assert renderer.counts == {"off": 2}
    renderer.windowed = True


def test_windowed_episodes_equal_full_frame_episodes() -> None:
    """Seeded episodes with random actions and pushes: the same observations and infos, frame
    by frame, with windowing on and off; camera_image() is the full frame of the current
    state whatever the step rendered."""
    on, off = make(), make()
    off._windowed = False
    rng = np.random.default_rng(4)
    frames = 0
    for episode in range(3):
        seed = int(rng.integers(1 << 30))
        actions = rng.uniform(-1, 1, (120, 2)).astype(np.float32)
        pushes = {int(k): rng.uniform(-1.5, 1.5, 2) for k in rng.integers(0, 120, 3)}
        results = []
        for env in (on, off):
            obs, info = env.reset(seed=seed)
            seq = [(obs.tobytes(), info["ball_area"], info["ball_visible"])]
            for t, a in enumerate(actions):
                if t in pushes:
                    env.push_ball(pushes[t])
                obs, reward, term, trunc, info = env.step(a)
                seq.append((obs.tobytes(), info["ball_area"], info["ball_visible"], reward,
                            term))
                if term:
                    break
            results.append(seq)
        assert results[0] == results[1]
        frames += len(results[0])
        np.testing.assert_array_equal(on.camera_image(), off.camera_image())
        np.testing.assert_array_equal(on.camera_image(),
                                      on._renderer.frame(on._camera_view())[..., :3])
    assert frames > 150
    # windows predicted on most frames (the guard sends some to the whole frame: "outline")
    assert on._renderer.counts["window"] + on._renderer.counts["outline"] > 0.8 * frames, \
        on._renderer.counts
    assert set(off._renderer.counts) == {"off"}
    on.close()
    off.close()
