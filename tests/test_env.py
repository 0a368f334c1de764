"""Tests of the camera model and cvq/BallChase-v0 (paper section 4.1)."""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pybullet
import pytest
from gymnasium.utils.env_checker import check_env

import cvq
import cvq.envs
from cvq import _core
from cvq.envs.camera import BallImage, CameraModel, segment_ball
from cvq.envs import ENV_ID, GOAL, IMAGE_SIZE, MAX_EPISODE_STEPS
from cvq.envs.ball_chase import BallChaseEnv

cvq.envs.register_envs()

GOAL_PX = np.array(GOAL)
CAM = CameraModel()
FINE = CameraModel(width=IMAGE_SIZE[0] * 8, height=IMAGE_SIZE[1] * 8)  # same angles, 8x the pixels
WIDTH, HEIGHT = IMAGE_SIZE


def make(**kwargs) -> BallChaseEnv:
    return BallChaseEnv(**kwargs)


def run(env: gym.Env, seed: int, n: int) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [np.copy(obs)]
    for _ in range(n):
        obs, _, term, _, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(np.copy(obs))
        if term:
            break
    return out


# ----------------------------------------------------------------------------- camera


class TestCameraGeometry:
    """The three facts of the paper that the half-angle reading makes consistent."""

    def test_visual_angles_are_35_and_30_degree_half_angles(self) -> None:
        # the ray through the middle of the right edge is 35 deg off axis, top edge 30 deg
        assert math.degrees(math.atan(CAM.cx / CAM.fx)) == pytest.approx(35.0)
        assert math.degrees(math.atan(CAM.cy / CAM.fy)) == pytest.approx(30.0)
        assert (CAM.width, CAM.height, CAM.tilt_deg) == (256, 220, 23.5)
        # the env's shared constants are the paper's: the image size and its centre
        assert IMAGE_SIZE == (CAM.width, CAM.height) == (256, 220)
        assert GOAL == (CAM.cx, CAM.cy) == (128.0, 110.0)
        # the optical axis points 23.5 deg below the horizon
        axis = CAM.rotation[2]
        assert math.degrees(math.atan2(-axis[2], axis[0])) == pytest.approx(23.5)

    def test_goal_is_the_ball_50cm_ahead(self) -> None:
        img = CAM.project_ball((0.5, 0.0, CAM.ball_radius))
        assert img.fully_in_view
        assert img.centroid == pytest.approx(GOAL, abs=1e-9)
        assert CAM.camera_height == pytest.approx(0.11 + 0.5 * math.tan(math.radians(23.5)))
        # and nowhere else on the floor: 5 cm nearer or farther moves it off the centre
        for d in (0.45, 0.55):
            c = CAM.project_ball((d, 0.0, CAM.ball_radius)).centroid
            assert abs(c[1] - GOAL[1]) > 5.0

    @pytest.mark.parametrize("bearing", [-10.0, 0.0, 10.0])
    def test_ball_3m_away_is_in_view(self, bearing: float) -> None:
        t = math.radians(bearing)
        img = CAM.project_ball((3 * math.cos(t), 3 * math.sin(t), CAM.ball_radius))
        assert img.visible and img.fully_in_view
        assert 20 < img.centroid[1] < 60  # well above the centre, well below the top

    def test_full_angle_reading_would_lose_the_3m_ball(self) -> None:
        # the contradiction the half-angle reading resolves
        full = CameraModel(half_angle_x_deg=17.5, half_angle_y_deg=15.0)
        assert full.project_ball((0.5, 0.0, 0.11)).centroid == pytest.approx(GOAL)
        assert not full.project_ball((3.0, 0.0, 0.11)).visible

    def test_projection_matrix_matches_pybullet(self) -> None:
        ours = np.array(CAM.projection_matrix(pixel_centres=False))
        aspect = math.tan(math.radians(35)) / math.tan(math.radians(30))
        ref = np.array(pybullet.computeProjectionMatrixFOV(60.0, aspect, CAM.near, CAM.far))
        np.testing.assert_allclose(ours, ref, atol=1e-6)

    def test_view_matrix_matches_pybullet(self) -> None:
        t = math.radians(23.5)
        yaw = 0.7
        q = pybullet.getQuaternionFromEuler([0, 0, yaw])
        base = [1.0, -2.0, 0.05]
        ours = np.array(CAM.view_matrix(base, q, base_height=0.05))
        eye = [1.0, -2.0, CAM.camera_height]
        fwd = [math.cos(t) * math.cos(yaw), math.cos(t) * math.sin(yaw), -math.sin(t)]
        up = [math.sin(t) * math.cos(yaw), math.sin(t) * math.sin(yaw), math.cos(t)]
        ref = np.array(pybullet.computeViewMatrix(eye, np.add(eye, fwd).tolist(), up))
        np.testing.assert_allclose(ours, ref, atol=1e-6)

    def test_closed_form_ellipse_matches_pixel_sampling(self) -> None:
        rng = np.random.default_rng(0)
        n = 0
        while n < 200:
            d, b = rng.uniform(0.4, 6.0), rng.uniform(-40, 40)
            t = math.radians(b)
            img = CAM.project_ball((d * math.cos(t), d * math.sin(t), 0.11))
            if not img.fully_in_view:
                continue
            n += 1
            c = CAM.robot_to_camera([d * math.cos(t), d * math.sin(t), 0.11])
            ras = CAM.rasterise(c)
            # pixel sampling of a small ellipse is coarse; of a large one, finer
            tol = 0.15 if img.area > 1000 else 0.3
            assert np.hypot(*np.subtract(img.centroid, ras.centroid)) < tol
            assert abs(ras.area - img.area) < 1.0 * math.sqrt(img.area)
            if n % 5 == 0:
                # sampled 8x finer the two agree to a hundredth of a pixel
                ras8 = FINE.rasterise(c)
                assert np.hypot(*np.subtract(img.centroid, np.divide(ras8.centroid, 8))) < 0.01
                assert ras8.area / 64 == pytest.approx(img.area, rel=0.002)

    def test_partial_and_invisible_balls(self) -> None:
        # part out of the left edge: visible, smaller, centroid inside the image. A camera
        # twice as wide with the same focal length sees the whole ellipse.
        wide = CameraModel(width=512, half_angle_x_deg=math.degrees(math.atan(2 * math.tan(math.radians(35)))))
        edge_bearing = math.degrees(math.atan(math.tan(math.radians(35))))
        t = math.radians(edge_bearing * 0.97)
        p = (math.cos(t), math.sin(t), 0.11)
        part, whole = CAM.project_ball(p), wide.project_ball(p)
        assert part.visible and not part.fully_in_view and whole.fully_in_view
        assert 0.2 * whole.area < part.area < 0.8 * whole.area
        assert 0 <= part.centroid[0] < 20 and whole.centroid[0] - GOAL[0] < part.centroid[0]
        # behind the robot, far outside the field, beside the camera: not visible
        for p in [(-1.0, 0.0, 0.11), (1.0, 3.0, 0.11), (0.0, 0.4, 0.11)]:
            assert not CAM.project_ball(p).visible

    def test_segmentation(self) -> None:
        img = np.full((HEIGHT, WIDTH, 3), 140, np.uint8)
        assert not segment_ball(img).visible
        yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH] + 0.5
        disk = (xx - 100.0) ** 2 + (yy - 60.0) ** 2 <= 20.0 ** 2
        # orange under two shades, as the renderer's diffuse light produces
        img[disk] = (200, 90, 0)
        img[disk & (xx > 100)] = (100, 45, 0)
        seg = segment_ball(img)
        assert seg.visible and seg.fully_in_view
        assert seg.centroid == pytest.approx((100.0, 60.0), abs=0.05)
        assert seg.area == disk.sum()
        # the robot's blue, black tyres, grey floor and white sky are not ball
        img[:10] = (38, 64, 166)
        img[10:20] = (20, 20, 20)
        img[20:30] = (255, 255, 255)
        assert segment_ball(img).area == disk.sum()


    def test_segmentation_reads_any_view(self) -> None:
        # the env segments pybullet's RGBA frame in place; any strides give the same answer
        rgba = np.full((HEIGHT, WIDTH, 4), 140, np.uint8)
        rgba[50:70, 30:45, :3] = (200, 90, 0)
        ref = segment_ball(np.ascontiguousarray(rgba[..., :3]))
        assert ref.centroid == (37.5, 60.0) and ref.area == 300 and ref.fully_in_view
        assert segment_ball(rgba) == segment_ball(rgba[..., :3]) == ref
        flipped = segment_ball(rgba[::-1, ::-1])
        assert flipped.centroid == (WIDTH - 37.5, HEIGHT - 60.0) and flipped.area == 300
        assert segment_ball(rgba[::2, ::3]).area == 10 * 5
        assert segment_ball(rgba[..., :3].tolist()) == ref  # a nested list is converted
        assert isinstance(ref, BallImage)
        with pytest.raises(TypeError, match="rgb.*uint8.*float64"):
            segment_ball(rgba.astype(np.float64))
        with pytest.raises(ValueError, match="rgb.*channels"):
            segment_ball(rgba[..., :2])

    def test_camera_values_checked_and_pickled(self) -> None:
        import pickle
        for kwargs, name in [({"width": 0}, "width"), ({"height": -2}, "height"),
                             ({"half_angle_x_deg": 90.0}, "half_angle_x_deg"),
                             ({"tilt_deg": float("nan")}, "tilt_deg"),
                             ({"ball_radius": -0.1}, "ball_radius"), ({"far": 0.001}, "far")]:
            with pytest.raises(ValueError, match=name):
                CameraModel(**kwargs)
        with pytest.raises(TypeError, match="width"):
            CameraModel(width="wide")  # type: ignore[arg-type]
        wide = CameraModel(width=512)
        back = pickle.loads(pickle.dumps(wide))
        assert back == wide and back != CAM and back.core == wide.core and back.fx == wide.fx
        assert pickle.loads(pickle.dumps(CAM.core)) == _core.Camera()
        # one point and a batch of points agree
        pts = np.array([[1.0, 0.2, 0.11], [3.0, -0.5, 0.0]])
        np.testing.assert_array_equal(CAM.robot_to_camera(pts)[1], CAM.robot_to_camera(pts[1]))
        np.testing.assert_array_equal(CAM.project_point(pts)[0], CAM.project_point(pts[0]))
        with pytest.raises(ValueError, match="p_robot"):
            CAM.project_point([1.0, 2.0])
        # the rotation's rows are the camera axes: orthonormal, right-handed
        np.testing.assert_allclose(CAM.rotation @ CAM.rotation.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(CAM.rotation) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- env


@pytest.fixture(scope="module")
def render_env() -> BallChaseEnv:
    env = make(camera="render")
    yield env
    env.close()


@pytest.fixture(scope="module")
def analytic_env() -> BallChaseEnv:
    env = make(camera="analytic")
    yield env
    env.close()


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
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    messages = [str(w.message) for w in caught if "alternative render modes" not in str(w.message)]
    assert not messages, messages
    env.close()


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_analytic(render_mode: str | None) -> None:
    env = make(camera="analytic", render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert not [w for w in caught if "alternative render modes" not in str(w.message)]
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


def test_rendered_and_analytic_centroids_agree(analytic_env: BallChaseEnv) -> None:
    """Random robot and ball poses (with the body pitching as it drives), fully in view."""
    rng = np.random.default_rng(1)
    env = analytic_env  # drive without rendering; camera_image() renders the pose once
    worst, n = 0.0, 0
    while n < 150:
        env.reset(seed=int(rng.integers(1 << 30)))
        for _ in range(int(rng.integers(0, 12))):
            env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        # log-uniform from touching the robot to 15 m (where the ball is a few pixels)
        env.place_ball(math.exp(rng.uniform(math.log(0.3), math.log(15.0))),
                       rng.uniform(-45, 45))
        ana = env.camera.project_ball(env.ball_in_robot_frame())
        if not ana.fully_in_view:
            continue
        seg = segment_ball(env.camera_image())
        assert seg.visible
        err = math.dist(ana.centroid, seg.centroid)
        worst = max(worst, err)
        n += 1
        # the renderer draws the sphere as an inscribed polygon: a little smaller
        assert 0.8 * ana.area - 5 < seg.area <= 1.02 * ana.area + 5
    assert worst <= 1.0, worst


def test_rendered_observation_agrees_with_the_model(render_env: BallChaseEnv) -> None:
    obs, info = render_env.reset(seed=11)
    ana = render_env.camera.project_ball(render_env.ball_in_robot_frame())
    assert math.dist(obs, ana.centroid) < 1.0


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


def test_close_twice_and_use_after_close() -> None:
    env = gym.make(ENV_ID, camera="analytic")
    env.reset(seed=0)
    env.close()
    env.close()
    with pytest.raises(RuntimeError):
        env.unwrapped.step(np.zeros(2, np.float32))


def test_async_vector_env() -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "fork"}, camera="analytic")
    obs, info = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 2) and obs.dtype == np.float32
    for _ in range(20):
        obs, rew, term, trunc, info = envs.step(np.tile(np.array([0.3, 0.4], np.float32), (2, 1)))
    assert obs.shape == (2, 2) and not np.array_equal(obs[0], obs[1])
    envs.close()
    # rendered, in workers that import everything afresh (no fork of this process's
    # pybullet clients): the same seed gives the same observations in both workers and here
    # ("cvq:" makes gymnasium import cvq, which registers the id, in the fresh worker)
    rendered = gym.vector.AsyncVectorEnv([lambda: gym.make("cvq:" + ENV_ID) for _ in range(2)],
                                         context="forkserver")
    obs, _ = rendered.reset(seed=[5, 5])
    for _ in range(3):
        obs, *_ = rendered.step(np.full((2, 2), 0.5, np.float32))
    rendered.close()
    assert ((obs >= 0) & (obs <= IMAGE_SIZE)).all()
    local = make()
    ref, _ = local.reset(seed=5)
    for _ in range(3):
        ref = local.step(np.full(2, 0.5, np.float32))[0]
    local.close()
    assert obs[0].tobytes() == obs[1].tobytes() == ref.tobytes()


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_500_resets_do_not_grow_memory() -> None:
    env = make(camera="analytic")
    for seed in range(50):
        env.reset(seed=seed)
        env.step(np.ones(2, np.float32))
    before = _rss_mb()
    for seed in range(500):
        env.reset(seed=seed)
        env.step(np.ones(2, np.float32))
    grown = _rss_mb() - before
    env.close()
    assert grown < 2.0, f"RSS grew {grown:.1f} MB over 500 resets"


def test_rendering_does_not_grow_memory(render_env: BallChaseEnv) -> None:
    for seed in range(20):
        render_env.reset(seed=seed)
    before = _rss_mb()
    for seed in range(150):
        render_env.reset(seed=seed)
    grown = _rss_mb() - before
    assert grown < 2.0, f"RSS grew {grown:.1f} MB over 150 rendered resets"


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


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_human_without_display_falls_back_with_a_clear_warning(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a display pybullet's GUI would print "cannot connect to X server" and exit the
    interpreter: a "human" env warns, saying why, and runs without a window instead (the
    process goes on, the physics and observations are those of any other env)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.warns(UserWarning, match="DISPLAY is not set.*without a window"):
        env = BallChaseEnv(render_mode="human")
    assert not env.sim.has_gui
    ref = make()
    a, b = run(env, 6, 10), run(ref, 6, 10)
    assert env.render() is None
    assert [x.tobytes() for x in a] == [y.tobytes() for y in b]
    env.close()
    env.close()
    ref.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_human_with_a_display_that_does_not_answer_falls_back() -> None:
    """A stale DISPLAY (a server that is gone) must not let pybullet exit the interpreter
    without a word: the env warns that the display does not answer and runs without a window.
    In a subprocess, since the failure this guards against ends the process."""
    script = """
import warnings, gymnasium as gym, cvq
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gym.make("cvq/BallChase-v0", render_mode="human")
assert not env.unwrapped.sim.has_gui
assert any("does not answer" in str(w.message) for w in caught), [str(w.message) for w in caught]
env.reset(seed=0)
env.step(env.action_space.sample())
env.close()
print("FELL BACK")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "DISPLAY": ":97"})
    assert "FELL BACK" in out.stdout, (out.returncode, out.stdout[-2000:], out.stderr[-2000:])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_check_env_with_defaults_headless(monkeypatch: pytest.MonkeyPatch) -> None:
    """gymnasium's check_env with its default arguments on an env made through gym.make: it
    makes the env again in every render mode, "human" included, which falls back to a
    window-less client when there is no display."""
    monkeypatch.delenv("DISPLAY", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(ENV_ID).unwrapped)
    messages = [str(w.message) for w in caught]
    assert any("without a window" in m for m in messages), messages
    assert all("without a window" in m for m in messages), messages


_QUIET_SCRIPT = """
import gymnasium as gym, numpy as np
import cvq
env = gym.make("cvq/BallChase-v0")
env.reset(seed=0)
for _ in range(3):
    env.step(np.zeros(2, np.float32))
env.close()
for mode, kw in (("sync", {}), ("async", {"context": "fork"}), ("async", {"context": "spawn"})):
    envs = gym.make_vec("cvq/BallChase-v0", num_envs=2, vectorization_mode=mode,
                        vector_kwargs=kw, camera="analytic")
    envs.reset(seed=[1, 2])
    envs.step(np.zeros((2, 2), np.float32))
    envs.close()
"""


def test_quiet_fresh_interpreter() -> None:
    """A fresh interpreter that imports cvq, makes, resets and steps the env (and sync and
    async vector envs, forked and spawned workers) prints nothing at all: pybullet's C-level
    chatter ("pybullet build time", "argv[0]=") is silenced at the file-descriptor level."""
    out = subprocess.run([sys.executable, "-c", _QUIET_SCRIPT], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONWARNINGS": "default"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout == "" and out.stderr == "", (out.stdout[-2000:], out.stderr[-2000:])


def test_quiet_keeps_python_output_and_restores_descriptors() -> None:
    """What Python prints around and inside the silenced block still arrives, in order, and
    the descriptors work afterwards, also when the block raises."""
    script = """
import os, sys
from cvq._pybullet import quiet, pybullet
print("before", flush=False)
try:
    with quiet():
        os.write(1, b"C-level chatter\\n")
        pybullet.connect(pybullet.DIRECT)
        raise KeyError("inside")
except KeyError:
    pass
print("after")
os.write(2, b"stderr works\\n")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "before\nafter\n" and out.stderr == "stderr works\n", out


_HUMAN_SCRIPT = """
import warnings
import gymnasium as gym, numpy as np, cvq
from gymnasium.utils.env_checker import check_env
env = gym.make("cvq/BallChase-v0", render_mode="human").unwrapped
assert env.sim.has_gui  # a display exists: the GUI opens
# with a spec, check_env also makes the other render modes (a second "human" env while this
# one holds the GUI) and closes an env twice
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(env)
bad = [str(w.message) for w in caught if "holds the pybullet GUI" not in str(w.message)]
assert not bad, bad
obs = env.reset(seed=4)[0]
for _ in range(5):
    obs = env.step(np.array([0.4, 0.6], np.float32))[0]
assert env.render() is None
env.close()
env.close()
ref = gym.make("cvq/BallChase-v0")
ref.reset(seed=4)
for _ in range(5):
    r = ref.step(np.array([0.4, 0.6], np.float32))[0]
assert r.tobytes() == obs.tobytes(), (r, obs)  # the GUI does not change the physics
print("HUMAN OK")
"""


def test_human_mode_under_a_display() -> None:
    """check_env in "human" mode (pybullet GUI), in a subprocess: needs an X display, or
    xvfb-run to make one. About 10 s (the GUI's start-up and software OpenGL)."""
    cmd = [sys.executable, "-c", _HUMAN_SCRIPT]
    if not os.environ.get("DISPLAY"):
        if shutil.which("xvfb-run") is None:
            pytest.skip("no X display and no xvfb-run")
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 640x480x24"] + cmd
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert "HUMAN OK" in out.stdout, out.stdout[-2000:] + out.stderr[-3000:]
