"""cvq/BallChase-v0's gymnasium API (paper section 4.1): registration, spaces, check_env,
reset and step, reset options, the task's rewards and ends, dynamics, argument checks."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import cvq
import cvq.envs
from chase import check_env_warnings, make, run
from cvq.envs import ENV_ID, GOAL, IMAGE_SIZE, MAX_EPISODE_STEPS
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import segment_ball

GOAL_PX = np.array(GOAL)
WIDTH, HEIGHT = IMAGE_SIZE


def test_registered_and_made_through_gymnasium() -> None:
    assert ENV_ID in gym.registry
    assert gym.registry[ENV_ID].max_episode_steps == MAX_EPISODE_STEPS
    cvq.envs.register_envs()  # idempotent
    env = gym.make(ENV_ID, camera="analytic")
    assert env.observation_space == gym.spaces.Box(
        np.array([0, 0], np.float32), np.array(IMAGE_SIZE, np.float32), dtype=np.float32)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    env.close()


@pytest.mark.parametrize("observation", ["centroid", "image", "both"])
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env(observation: str, render_mode: str | None) -> None:
    # built directly (no spec) so check_env does not try "human", which needs a display
    env = make(observation=observation, render_mode=render_mode)
    messages = check_env_warnings(env)
    assert not messages, messages
    env.close()


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_analytic(render_mode: str | None) -> None:
    env = make(camera="analytic", render_mode=render_mode)
    messages = check_env_warnings(env)
    assert not messages, messages
    env.close()


def test_goal_at_50cm_in_both_camera_modes(render_env: BallChaseEnv,
                                           analytic_env: BallChaseEnv) -> None:
    for env in (render_env, analytic_env):
        obs, info = env.reset(options={"ball_distance": 0.5, "ball_bearing": 0.0})
        assert np.hypot(*(obs - GOAL_PX)) < 1.0, obs
        assert info["goal_reached"] and info["ball_visible"]
        obs, reward, term, trunc, info = env.step(np.zeros(2, np.float32))
        assert reward == 1.0 and term and not trunc and info["goal_reached"]


def test_goal_does_not_terminate_when_asked() -> None:
    """terminate_on_goal=False: the goal pays 1 per frame and sets goal_reached, the episode
    goes on; losing the ball still terminates."""
    env = make(camera="analytic", terminate_on_goal=False)
    assert env.terminate_on_goal is False and make(camera="analytic").terminate_on_goal is True
    env.reset(seed=0, options={"ball_distance": 0.5, "ball_bearing": 0.0})
    for _ in range(5):
        obs, reward, term, trunc, info = env.step(np.zeros(2, np.float32))
        assert reward == 1.0 and not term and not trunc and info["goal_reached"]
        assert isinstance(term, bool)
    env.reset(seed=0, options={"ball_distance": 0.5, "ball_bearing": 0.0})
    for _ in range(60):  # spin in place until the ball leaves the image
        obs, reward, term, trunc, info = env.step(np.array([1.0, -1.0], np.float32))
        if term:
            break
    assert term and info["ball_lost"] and not info["goal_reached"] and reward == 0.0
    env.close()
    with pytest.raises(TypeError, match="terminate_on_goal"):
        BallChaseEnv(terminate_on_goal="no")
    # through gymnasium.make, with the time limit still truncating
    genv = gym.make(ENV_ID, camera="analytic", terminate_on_goal=False)
    assert genv.unwrapped.terminate_on_goal is False
    genv.close()


def test_step_response_start_3m_in_view(render_env: BallChaseEnv) -> None:
    obs, info = render_env.reset(options={"ball_distance": 3.0, "ball_bearing": 10.0})
    assert info["ball_visible"] and not info["goal_reached"]
    assert obs[0] < GOAL[0] and obs[1] < 60  # to the left and far up
    t = math.radians(10.0)
    np.testing.assert_allclose(info["ball_position"], [3 * math.cos(t), 3 * math.sin(t)], atol=1e-3)
    assert 100 < info["ball_area"] < 300


def test_images_are_always_full_frames() -> None:
    env = make(observation="both")
    env.reset(seed=2)
    obs = env.step(np.zeros(2, np.float32))[0]
    tally = env._renderer.tally  # no window when an image is asked for
    assert tally.scene_frames == 2 and tally.windows == tally.whole_frames == tally.unseen == 0
    np.testing.assert_array_equal(obs["image"], env.camera_image())
    assert obs["image"].shape == (HEIGHT, WIDTH, 3)
    env.close()


def test_determinism_and_independent_instances() -> None:
    for camera in ("analytic", "render"):
        a, b = make(camera=camera), make(camera=camera)
        first = run(a, 7, 40)
        run(b, 8, 15)  # interleave: b's episode must not disturb a's
        run(a, 9, 15)
        again = run(a, 7, 40)
        other = run(b, 7, 40)
        assert len(first) == len(again) == len(other) > 1
        for x, y, z in zip(first, again, other):
            assert x.tobytes() == y.tobytes() == z.tobytes()
        a.close()
        b.close()


def test_random_start_has_ball_in_view(analytic_env: BallChaseEnv) -> None:
    distances = []
    for seed in range(60):
        obs, info = analytic_env.reset(seed=seed)
        assert info["ball_visible"] and not info["goal_reached"]
        assert analytic_env.observation_space.contains(obs)
        img = analytic_env.camera.project_ball(analytic_env.ball_in_robot_frame())
        assert img.fully_in_view
        distances.append(np.hypot(*info["ball_position"]))
    assert 0.8 <= min(distances) and max(distances) <= 3.0 and max(distances) > 2.5


def test_reset_options_validation(analytic_env: BallChaseEnv) -> None:
    with pytest.raises(ValueError):
        analytic_env.reset(options={"ball_distance": 0.1, "ball_bearing": 0.0})
    with pytest.raises(ValueError):
        analytic_env.reset(options={"ball_dist": 1.0})
    obs, info = analytic_env.reset(seed=3, options={"ball_bearing": -20.0})
    assert info["ball_visible"] and obs[0] > GOAL[0]  # to the right
    assert math.degrees(math.atan2(*info["ball_position"][::-1])) == pytest.approx(-20.0, abs=0.01)


def test_reset_options_out_of_view_refused(analytic_env: BallChaseEnv) -> None:
    """Reset options that would start the ball where the camera cannot show it are refused
    like the near side, naming the option and the allowed range (issue 14)."""
    env = analytic_env
    for options, name, allowed in [
        ({"ball_distance": 100.0}, r"options\['ball_distance'\]", r"\[0.3, 20.0\]"),
        ({"ball_distance": 0.1}, r"options\['ball_distance'\]", r"\[0.3, 20.0\]"),
        ({"ball_distance": 20.5, "ball_bearing": 0.0}, r"options\['ball_distance'\]", "20.0"),
        ({"ball_distance": 3.0, "ball_bearing": 40.0}, r"options\['ball_bearing'\]",
         r"\[-35.7\d, 35.7\d\].*3.0 m"),
        ({"ball_distance": 2.0, "ball_bearing": -120.0}, r"options\['ball_bearing'\]",
         r"\[-37.3\d, 37.3\d\]"),
        ({"ball_bearing": 75.0}, r"options\['ball_bearing'\]", "start_distance_range"),
    ]:
        with pytest.raises(ValueError, match=f"{name}.*{allowed}"):
            env.reset(seed=0, options=options)
    # the limits themselves are accepted: the ball is in view, and the episode goes on
    for d in (0.3, 0.5, 3.0, 20.0):
        b = env.widest_bearing(d)
        for options in ({"ball_distance": d, "ball_bearing": 0.999 * b},
                        {"ball_distance": d, "ball_bearing": -0.999 * b}, {"ball_distance": d}):
            obs, info = env.reset(seed=1, options=options)
            assert info["ball_visible"], options
            assert not env.step(np.zeros(2, np.float32))[4]["ball_lost"], options
    # a bearing alone is drawn with distances that show it; the widest is at the nearest
    # start distance, where the ball is then put if no draw shows it whole
    lo = env.start_distance_range[0]
    for b in (0.99 * env.widest_bearing(lo), -30.0):
        obs, info = env.reset(seed=2, options={"ball_bearing": b})
        assert info["ball_visible"], b
    # the constructor's start range is held to the same distances
    with pytest.raises(ValueError, match="start_distance_range.*20.0"):
        BallChaseEnv(start_distance_range=(1.0, 25.0))


def test_ball_lost_and_invisible_observation(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    # moved out of view: the episode ends on the next frame, holding the last centroid
    first, info = env.reset(options={"ball_distance": 2.0, "ball_bearing": 10.0})
    env.place_ball(2.0, 120.0)
    obs, reward, term, _, info = env.step(np.zeros(2, np.float32))
    assert term and info["ball_lost"] and not info["ball_visible"] and reward == 0.0
    np.testing.assert_array_equal(obs, first)
    # seen, then spun away from: the last centroid is held and it is in the space
    env.reset(options={"ball_distance": 1.5, "ball_bearing": -25.0})
    last = None
    for _ in range(60):
        obs, reward, term, _, info = env.step(np.array([-1.0, 1.0], np.float32))
        assert env.observation_space.contains(obs)
        if term:
            break
        last = obs
    assert term and info["ball_lost"] and not info["ball_visible"]
    np.testing.assert_array_equal(obs, last)
    penal = make(camera="analytic", lost_penalty=1.0)
    penal.reset(options={"ball_distance": 2.0, "ball_bearing": 0.0})
    penal.place_ball(2.0, 120.0)
    assert penal.step(np.zeros(2, np.float32))[1] == -1.0
    penal.close()


def test_actions_clipped_and_nan_rejected(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    env.reset(seed=0, options={"ball_distance": 2.0, "ball_bearing": 0.0})
    big = [env.step(np.array([5.0, 5.0]))[0] for _ in range(5)]
    env.reset(seed=0, options={"ball_distance": 2.0, "ball_bearing": 0.0})
    one = [env.step(np.array([1.0, 1.0], np.float32))[0] for _ in range(5)]
    for x, y in zip(big, one):
        assert x.tobytes() == y.tobytes()
    with pytest.raises(ValueError):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError):
        env.step(np.zeros(3))


def test_every_action_form_steps_alike(analytic_env: BallChaseEnv) -> None:
    """step() takes float32/float64 arrays of shape (2,) without its generic checks: they must
    give the observations, rewards and infos that the same numbers give as a list, a tuple, a
    (1, 2) array or a float16 array (the generic path), and a NaN in them must still raise."""
    env = analytic_env
    # exact in float16, one beyond the box (clipped)
    torques = [(0.75, -0.25), (1.5, 0.875), (-0.375, -1.0)]
    forms = [lambda a: np.array(a, np.float32), lambda a: np.array(a), list, tuple,
             lambda a: np.array([a]), lambda a: np.array(a, np.float16)]
    runs = []
    for form in forms:
        env.reset(seed=3, options={"ball_distance": 1.0, "ball_bearing": 5.0})
        runs.append([env.step(form(a)) for a in torques for _ in range(4)])
    for run in runs[1:]:
        for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(runs[0], run):
            assert o1.tobytes() == o2.tobytes() and o1.dtype == o2.dtype
            assert (r1, t1, u1) == (r2, t2, u2)
            assert i1.keys() == i2.keys()
            for k in i1:
                assert type(i1[k]) is type(i2[k])
                np.testing.assert_array_equal(i1[k], i2[k])
    # the torques moved the robot: the runs compare something
    assert runs[0][0][4]["robot_pose"].tolist() != runs[0][-1][4]["robot_pose"].tolist()
    for dtype in (np.float32, np.float64):
        with pytest.raises(ValueError, match="action contains NaN"):
            env.step(np.array([0.1, np.nan], dtype))


def test_dynamics_saturate_and_turn(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    env.reset(options={"ball_distance": 20.0, "ball_bearing": 0.0})
    xs = [env.step(np.array([1.0, 1.0], np.float32))[4]["robot_pose"][0] for _ in range(120)]
    v = np.diff(xs) * 30.0
    assert 0.5 <= v[-1] <= 0.8  # top speed
    assert abs(v[-1] - v[-30]) < 0.01  # saturated
    assert v[5] < 0.8 * v[-1]  # but not instantly
    # a spin moves a centred ball by many pixels within three frames
    obs0, _ = env.reset(options={"ball_distance": 1.5, "ball_bearing": 0.0})
    for _ in range(3):
        obs = env.step(np.array([0.6, -0.6], np.float32))[0]
    assert obs[0] - obs0[0] < -5.0  # robot turns right, ball moves left in the image


def test_place_and_push_ball(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    env.reset(options={"ball_distance": 2.0, "ball_bearing": 15.0})
    obs0 = env.step(np.zeros(2, np.float32))[0]
    env.push_ball((0.0, -1.0))  # to the robot's right
    for _ in range(15):
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert obs[0] > obs0[0] + 20
    assert info["ball_position"][1] < math.sin(math.radians(15)) * 2.0 - 0.3
    env.place_ball(0.8, -5.0)
    info = env.step(np.zeros(2, np.float32))[4]
    np.testing.assert_allclose(np.hypot(*info["ball_position"]), 0.8, atol=0.01)
    with pytest.raises(ValueError):
        env.push_ball((np.nan, 0.0))


def test_info_carries_the_ball_in_world_coordinates(analytic_env: BallChaseEnv) -> None:
    """info["ball_world"] is the ball's world (x, y): the robot pose and the robot-frame ball
    position agree with it, and with pybullet's own report."""
    env = analytic_env
    env.reset(seed=5)
    for k in range(40):
        info = env.step(np.array([0.8, 0.3 if k < 20 else -0.4], np.float32))[4]
    x, y, yaw = info["robot_pose"]
    bx, by = info["ball_position"]
    rotated = [x + math.cos(yaw) * bx - math.sin(yaw) * by,
               y + math.sin(yaw) * bx + math.cos(yaw) * by]
    # the robot frame is the base's, whose small pitch and roll the planar rotation ignores
    np.testing.assert_allclose(info["ball_world"], rotated, atol=2e-3)
    np.testing.assert_array_equal(info["ball_world"],
                                  env.sim.base_pose(env.task.ball)[0][:2])
    assert info["ball_world"].shape == (2,) and info["ball_world"].dtype == np.float64


def test_observation_modes_and_images() -> None:
    env = make(camera="analytic", observation="both", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["image"].shape == (HEIGHT, WIDTH, 3) and obs["image"].dtype == np.uint8
    seg = segment_ball(obs["image"])
    assert math.dist(seg.centroid, obs["centroid"]) < 1.0
    np.testing.assert_array_equal(env.camera_image(), obs["image"])
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    env.close()


def test_time_limit_truncates() -> None:
    env = gym.make(ENV_ID, camera="analytic")
    env.reset(seed=0, options={"ball_distance": 3.0, "ball_bearing": 0.0})
    for t in range(MAX_EPISODE_STEPS):
        _, _, term, trunc, _ = env.step(np.zeros(2, np.float32))
        assert not term
    assert trunc
    env.close()


def test_robot_pushes_the_ball(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    env.reset(options={"ball_distance": 1.0, "ball_bearing": 0.0})
    for _ in range(80):  # drive straight on, past the goal
        info = env.step(np.ones(2, np.float32))[4]
    # the robot has driven well past the ball's start, and the ball rides in front of it
    assert info["robot_pose"][0] > 1.2
    assert 0.2 < info["ball_position"][0] < 0.3 and abs(info["ball_position"][1]) < 0.05


@pytest.mark.parametrize("kwargs, error, name", [
    ({"goal_tolerance": "a"}, TypeError, "goal_tolerance"),
    ({"goal_tolerance": 0.0}, ValueError, "goal_tolerance"),
    ({"goal_tolerance": float("inf")}, ValueError, "goal_tolerance"),
    ({"lost_penalty": float("nan")}, ValueError, "lost_penalty"),
    ({"lost_penalty": None}, TypeError, "lost_penalty"),
    ({"start_distance_range": 3.0}, TypeError, "start_distance_range"),
    ({"start_distance_range": (1.0, 2.0, 3.0)}, ValueError, "start_distance_range"),
    ({"start_distance_range": (3.0, 0.8)}, ValueError, "start_distance_range"),
    ({"start_distance_range": (0.1, 2.0)}, ValueError, "start_distance_range"),
    ({"start_distance_range": (0.8, float("nan"))}, ValueError, "start_distance_range"),
    ({"start_bearing_range": -5.0}, ValueError, "start_bearing_range"),
    ({"camera": "pinhole"}, ValueError, "camera"),
    ({"observation": "pixels"}, ValueError, "observation"),
    ({"render_mode": "rgb"}, ValueError, "render_mode"),
])
def test_constructor_arguments_validated(kwargs: dict, error: type, name: str) -> None:
    with pytest.raises(error, match=name.replace("[", r"\[")):
        BallChaseEnv(**kwargs)


def test_call_arguments_validated(analytic_env: BallChaseEnv) -> None:
    env = analytic_env
    env.reset(seed=0)
    bad_resets = [
        ([1, 2], TypeError, "options"),
        ({"ball_distance": float("nan")}, ValueError, "ball_distance"),
        ({"ball_distance": "far"}, TypeError, "ball_distance"),
        ({"ball_bearing": float("inf")}, ValueError, "ball_bearing"),
        ({"ball_distance": 0.2}, ValueError, "ball_distance"),
        ({"ball_distance": 100}, ValueError, "ball_distance"),
        ({"ball_distance": 2.0, "ball_bearing": 120}, ValueError, "ball_bearing"),
    ]
    for options, error, name in bad_resets:
        with pytest.raises(error, match=name):
            env.reset(options=options)
    env.reset(seed=0)
    for action, error in [(None, TypeError), ("ab", TypeError), (np.array([1j, 0]), TypeError),
                          (0.5, ValueError), ([0.1, 0.2, 0.3], ValueError),
                          ([np.nan, 0.0], ValueError)]:
        with pytest.raises(error, match="action"):
            env.step(action)
    with pytest.raises(TypeError, match="distance"):
        env.place_ball("far", 0.0)
    with pytest.raises(ValueError, match="bearing"):
        env.place_ball(1.0, float("nan"))
    with pytest.raises(TypeError, match="velocity_xy"):
        env.push_ball(None)
    with pytest.raises(ValueError, match="velocity_xy"):
        env.push_ball((1e300, 0.0))  # would break the simulation
    # the env is still usable after all of that
    assert env.step(np.zeros(2, np.float32))[4]["ball_visible"]
