"""Tests of cvq/BallShoot-v0: the goal's projection against the render, the goal line, the
starts by difficulty, the lost states, bad options and determinism."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import cvq.envs
from cvq.envs import IMAGE_SIZE, SHOOT_ENV_ID, SHOOT_MAX_EPISODE_STEPS
from chase import check_env_warnings
from cvq.envs.ball_shoot import BallShootEnv
from cvq.envs.camera import segment_ball, segment_goal
from cvq.envs.shoot_task import GOAL_SCORED, OUT_OF_FIELD

cvq.envs.register_envs()
WIDTH, HEIGHT = IMAGE_SIZE
FORWARD = np.array([1.0, 1.0], np.float32)


@pytest.fixture(scope="module")
def env() -> BallShootEnv:
    e = BallShootEnv(camera="analytic")
    yield e
    e.close()


def roll(env: BallShootEnv, ball: tuple[float, float], velocity: tuple[float, float],
         frames: int = 120) -> tuple[float, bool, dict]:
    """The ball at ``ball`` set rolling at ``velocity`` (world, m/s), the robot idle far behind
    it: the reward and termination of the frame the episode ends (or the last)."""
    env.reset(seed=0, options={"ball_position": ball, "robot_pose": (-2.0, 0.0, 0.0)})
    env.set_ball_velocity(velocity)
    for _ in range(frames):
        _, reward, term, _, info = env.step(np.zeros(2, np.float32))
        if term:
            return float(reward), term, info
    return float(reward), term, info


def test_registered_spaces_and_time_limit() -> None:
    assert gym.registry[SHOOT_ENV_ID].max_episode_steps == SHOOT_MAX_EPISODE_STEPS
    e = gym.make(SHOOT_ENV_ID, camera="analytic")
    assert e.observation_space == gym.spaces.Box(
        np.zeros(4, np.float32), np.array([WIDTH, HEIGHT, WIDTH, HEIGHT], np.float32))
    assert e.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    e.reset(seed=3, options={"difficulty": 1.0, "ball_position": (-2.0, 1.0),
                             "robot_pose": (-2.0, -1.0, math.pi / 2)})
    steps, trunc = 0, False
    while not trunc:  # the robot standing still: the ball never moves
        _, _, term, trunc, _ = e.step(np.zeros(2, np.float32))
        assert not term
        steps += 1
    assert steps == SHOOT_MAX_EPISODE_STEPS
    e.close()
    wide = BallShootEnv(camera="analytic", goal_width=True)
    obs, info = wide.reset(seed=0, options={"difficulty": 0.0})
    assert obs.shape == (5,) and wide.observation_space.contains(obs)
    assert info["goal_visible"] and obs[4] == pytest.approx(info["goal_width"]) and obs[4] > 10
    wide.close()


@pytest.mark.parametrize("camera", ["analytic", "render"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env(camera: str, render_mode: str | None) -> None:
    e = BallShootEnv(camera=camera, render_mode=render_mode)
    messages = check_env_warnings(e)
    assert not messages, messages
    e.close()


def test_sb3_check_env() -> None:
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    for camera in ("analytic", "render"):
        e = BallShootEnv(camera=camera)
        env_checker.check_env(e)
        e.close()


def test_goal_line_geometry(env: BallShootEnv) -> None:
    task = env.task
    # between the posts, on and past the line: a goal; beside the posts or behind: out
    assert task.outcome((3.0, 0.0)) == GOAL_SCORED
    assert task.outcome((3.05, 0.49)) == GOAL_SCORED
    assert task.outcome((2.99, 0.0)) is None
    assert task.outcome((3.05, 0.51)) == OUT_OF_FIELD
    assert task.outcome((3.05, -0.8)) == OUT_OF_FIELD
    assert task.outcome((0.0, 2.01)) == OUT_OF_FIELD
    assert task.outcome((-3.01, 0.0)) == OUT_OF_FIELD
    assert task.outcome((2.9, 1.9)) is None


def test_ball_pushed_in_scores(env: BallShootEnv) -> None:
    reward, term, info = roll(env, (2.5, 0.1), (2.0, 0.0))
    assert (reward, term, info["end"]) == (1.0, True, GOAL_SCORED)
    assert info["ball_world"][0] >= 3.0 and abs(info["ball_world"][1]) < 0.5


def test_ball_past_a_post_or_over_a_side_line_scores_nothing(env: BallShootEnv) -> None:
    for ball, velocity in (((2.5, 0.8), (2.0, 0.0)), ((2.5, -0.9), (2.0, 0.3)),
                           ((0.0, 1.5), (0.0, 2.0)), ((-2.5, 0.0), (-2.0, 0.0))):
        reward, term, info = roll(env, ball, velocity)
        assert (reward, term, info["end"]) == (0.0, True, OUT_OF_FIELD), (ball, velocity)


def test_the_posts_are_solid(env: BallShootEnv) -> None:
    # straight at the left post's middle: the ball bounces off it, never through it
    env.reset(seed=0, options={"ball_position": (2.6, 0.525), "robot_pose": (-2.0, 0.0, 0.0)})
    env.set_ball_velocity((2.0, 0.0))
    xs = []
    for _ in range(60):
        _, reward, term, _, info = env.step(np.zeros(2, np.float32))
        xs.append(info["ball_world"][0])
        assert reward == 0.0
        if term:
            break
    assert max(xs) < 3.0 - 0.11 + 0.02  # the ball's front stops at the post's face


def test_rolling_ball_stops(env: BallShootEnv) -> None:
    env.reset(seed=0, options={"ball_position": (-2.0, 0.0), "robot_pose": (-2.6, 1.0, 0.0)})
    env.set_ball_velocity((1.0, 0.0))
    for _ in range(300):
        _, _, term, _, info = env.step(np.zeros(2, np.float32))
        assert not term
    x = info["ball_world"][0]
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert -2.0 < x < 2.9 and abs(info["ball_world"][0] - x) < 1e-3


def test_easy_starts_score_by_driving_straight(env: BallShootEnv) -> None:
    scored = 0
    for seed in range(20):
        obs, info = env.reset(seed=seed, options={"difficulty": 0.0})
        assert info["ball_visible"] and info["goal_visible"]
        for _ in range(90):
            _, reward, term, _, info = env.step(FORWARD)
            if term:
                break
        scored += reward == 1.0
    assert scored >= 18, scored


def test_hard_starts_anywhere_with_the_ball_in_view(env: BallShootEnv) -> None:
    balls, robots, goal_seen = [], [], 0
    for seed in range(40):
        _, info = env.reset(seed=seed, options={"difficulty": 1.0})
        assert info["ball_visible"] and info["end"] is None
        balls.append(info["ball_world"])
        robots.append(info["robot_pose"][:2])
        goal_seen += info["goal_visible"]
    balls, robots = np.array(balls), np.array(robots)
    # spread over the field, both halves and both sides, inside it
    assert balls[:, 0].min() < -1.0 and balls[:, 0].max() > 1.0
    assert balls[:, 1].min() < -0.8 and balls[:, 1].max() > 0.8
    assert np.all(np.abs(robots) < [3.0, 2.0])
    assert 0 < goal_seen < 40  # the goal is often out of view


def test_default_difficulty_is_drawn(env: BallShootEnv) -> None:
    ds = [env.reset(seed=s)[1]["difficulty"] for s in range(30)]
    assert min(ds) < 0.2 and max(ds) > 0.8
    assert env.reset(seed=5)[1]["difficulty"] == ds[5]


def test_lost_objects_sit_on_the_border_they_left_by(env: BallShootEnv) -> None:
    obs, info = env.reset(seed=0, options={"difficulty": 0.0})
    assert info["ball_visible"] and info["goal_visible"]
    # spin to the left: both slide right in the image and leave by the right border
    lost = None
    for _ in range(60):
        obs, _, term, _, info = env.step(np.array([-1.0, 1.0], np.float32))
        assert not term
        if not info["ball_visible"] and not info["goal_visible"]:
            lost = obs
            break
    assert lost is not None
    assert lost[0] == WIDTH and lost[2] == WIDTH
    # facing away from a goal never seen: the border on its side
    obs, info = env.reset(seed=0, options={"ball_position": (0.0, 0.0),
                                           "robot_pose": (-0.5, 0.0, -math.pi)})
    assert not info["goal_visible"] and not info["ball_visible"]
    obs, info = env.reset(seed=0, options={"ball_position": (0.0, -1.0),
                                           "robot_pose": (0.0, -0.5, -math.pi / 2)})
    # facing -y, the goal (at +x) is to the robot's left: x = 0
    assert not info["goal_visible"] and obs[2] == 0.0 and obs[3] == env.camera.cy
    assert info["ball_visible"] and 0 < obs[0] < WIDTH


@pytest.mark.parametrize("options, error, name", [
    ({"speed": 1}, ValueError, "speed"),
    ({"difficulty": 1.5}, ValueError, "difficulty"),
    ({"difficulty": -0.1}, ValueError, "difficulty"),
    ({"difficulty": "easy"}, TypeError, "difficulty"),
    ({"difficulty": float("nan")}, ValueError, "difficulty"),
    ({"ball_position": (5.0, 0.0)}, ValueError, "ball_position"),
    ({"ball_position": 1.0}, TypeError, "ball_position"),
    ({"ball_position": (1.0, 2.0, 3.0)}, ValueError, "ball_position"),
    ({"robot_pose": (0.0, 0.0)}, TypeError, "robot_pose"),
    ({"robot_pose": (0.0, 0.0, "north")}, TypeError, "robot_pose"),
    ({"ball_position": (0.0, 0.0), "robot_pose": (0.1, 0.0, 0.0)}, ValueError, "ball"),
])
def test_bad_reset_options(env: BallShootEnv, options: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name):
        env.reset(seed=0, options=options)
    with pytest.raises(TypeError, match="options"):
        env.reset(options=[("difficulty", 0.5)])  # type: ignore[arg-type]


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="camera"):
        BallShootEnv(camera="stereo")
    with pytest.raises(TypeError, match="goal_width"):
        BallShootEnv(goal_width=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="render_mode"):
        BallShootEnv(render_mode="ascii")


def test_determinism_by_seed() -> None:
    def episode(e: BallShootEnv, seed: int) -> list[np.ndarray]:
        rng = np.random.default_rng(seed)
        out = [e.reset(seed=seed)[0]]
        for _ in range(80):
            obs, _, term, trunc, _ = e.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append(obs)
            if term or trunc:
                break
        return out

    a, b = BallShootEnv(camera="analytic"), BallShootEnv(camera="analytic")
    first = episode(a, 7)
    episode(a, 8)  # another episode in between changes nothing
    for x, y in zip(first, episode(a, 7), strict=True):
        assert np.array_equal(x, y)
    for x, y in zip(first, episode(b, 7), strict=True):
        assert np.array_equal(x, y)
    assert not np.array_equal(episode(b, 9)[0], first[0])
    a.close()
    b.close()


@pytest.mark.slow
def test_goal_and_ball_projection_against_the_render(env: BallShootEnv) -> None:
    """Seeded poses all over the field: where the rendered frame and the camera model both see
    an object (the goal: at least 20 px, and the ball's window not overlapping the goal's
    columns, since the model does not know the ball hides the panel), their centroids and the
    goal's width agree within 1 px."""
    tolerance = 1.0
    rng = np.random.default_rng(2)
    task, cam = env.task, env.camera
    goals, balls, worst_goal, worst_ball, worst_width = 0, 0, 0.0, 0.0, 0.0
    for _ in range(600):
        if goals >= 100 and balls >= 100:
            break
        robot = (rng.uniform(-2.8, 2.8), rng.uniform(-1.8, 1.8))
        heading = rng.uniform(-math.pi, math.pi) if rng.random() < 0.3 else \
            math.atan2(-robot[1], 3.2 - robot[0]) + rng.uniform(-0.8, 0.8)
        d, b = rng.uniform(0.35, 4.0), rng.uniform(-0.7, 0.7)
        ball = (robot[0] + d * math.cos(heading + b), robot[1] + d * math.sin(heading + b))
        if not (abs(ball[0]) < 2.9 and abs(ball[1]) < 1.9):
            continue
        env.reset(seed=int(rng.integers(1 << 30)),
                  options={"ball_position": ball, "robot_pose": (*robot, heading)})
        for _ in range(int(rng.integers(0, 6))):  # the body pitching as it drives
            _, _, term, _, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        pos, _, rot = env.robot.pose()
        ana_goal = cam.project_panel(pos, rot, task.panel, env.robot.base_height)
        ana_ball = cam.project_ball(env._poses()[0])
        frame = env.camera_image()
        seg_goal, seg_ball = segment_goal(frame), segment_ball(frame)
        if ana_ball.fully_in_view:
            assert seg_ball.visible
            worst_ball = max(worst_ball, math.dist(ana_ball.centroid, seg_ball.centroid))
            balls += 1
        window = cam.ball_window(env._poses()[0])
        left, right = ana_goal.centroid[0] - ana_goal.width / 2, \
            ana_goal.centroid[0] + ana_goal.width / 2
        hidden = window is not None and window.x0 < right + 1 and window.x0 + window.width > left - 1
        if ana_goal.visible and ana_goal.area >= 20 and not hidden:
            assert seg_goal.visible
            worst_goal = max(worst_goal, math.dist(ana_goal.centroid, seg_goal.centroid))
            worst_width = max(worst_width, abs(ana_goal.width - seg_goal.width))
            assert abs(seg_goal.area - ana_goal.area) <= 0.05 * ana_goal.area + 20
            goals += 1
    assert goals >= 100 and balls >= 100, (goals, balls)
    assert worst_ball <= tolerance, worst_ball
    assert worst_goal <= tolerance, worst_goal
    assert worst_width <= tolerance, worst_width


def test_rendered_env_observes_what_the_model_predicts() -> None:
    rendered, analytic = BallShootEnv(camera="render"), BallShootEnv(camera="analytic")
    for seed in range(5):
        # the robot 0.5 m off the goal's axis: the ball does not hide the panel's middle
        opts = {"ball_position": (1.5, -0.6), "robot_pose": (0.5, 0.0, -0.25)}
        o_r, i_r = rendered.reset(seed=seed, options=opts)
        o_a, i_a = analytic.reset(seed=seed, options=opts)
        assert i_r["ball_visible"] and i_r["goal_visible"]
        assert math.dist(o_r[:2], o_a[:2]) <= 1.0 and math.dist(o_r[2:], o_a[2:]) <= 1.0
    rendered.close()
    analytic.close()
