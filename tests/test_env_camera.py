"""The camera model of cvq/BallChase-v0 (paper section 4.1): the geometry of the paper's
camera, the closed-form ellipse, segmentation, and the analytic camera against pybullet's
rendered one."""
from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from cvq import _core
from cvq.envs import GOAL, IMAGE_SIZE
from cvq.envs.ball_chase import BallChaseEnv
from cvq.envs.camera import BallImage, CameraModel, segment_ball
from loops import bounded

CAM = CameraModel()
FINE = CameraModel(width=IMAGE_SIZE[0] * 8, height=IMAGE_SIZE[1] * 8)  # same angles, 8x the pixels
WIDTH, HEIGHT = IMAGE_SIZE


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
        for _ in bounded(2000, "200 balls fully in view"):
            if n == 200:
                break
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


@pytest.mark.slow  # a pixel sweep
def test_rendered_and_analytic_centroids_agree(analytic_env: BallChaseEnv) -> None:
    """Random robot and ball poses (with the body pitching as it drives), fully in view."""
    rng = np.random.default_rng(1)
    env = analytic_env  # drive without rendering; camera_image() renders the pose once
    worst, n = 0.0, 0
    for _ in bounded(1500, "150 poses with the ball fully in view"):
        if n == 150:
            break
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
