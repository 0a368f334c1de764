"""The robot's camera: one pinhole model shared by the rendered and the analytic pipeline.

Frames used throughout:

* robot frame: origin on the floor under the robot's centre (midpoint of the wheel axle),
  x forward, y left, z up, metres;
* camera frame (OpenCV convention): z along the optical axis, x to the right, y down;
* image: continuous pixel coordinates, x (column) to the right and y (row) down, with the
  top-left corner of the image at (0, 0); pixel (row i, column j) covers
  [j, j+1) x [i, i+1) and is sampled at its centre (j + 0.5, i + 0.5).

Geometry (paper section 4.1). The paper gives visual angles of 35 deg (horizontal) and 30 deg
(vertical), a tilt of 23.5 deg, a 256 x 220 image, the goal centroid (128, 110) with the ball
about 50 cm ahead, and a step response that starts with the ball 3 m away *and in view*.
Read as full angles these cannot all hold: with a 30 deg full vertical angle and the ball
centred at 0.5 m, a ball 3 m away sits about 19 deg above the optical axis, outside the 15 deg
half-angle. We therefore read 35 and 30 deg as half-angles (full fields of view of 70 x 60
deg). The principal point is the image centre (128, 110), so the goal "ball at the image
centre" is the ball centre on the optical axis, which fixes the camera height:

    height = ball_radius + (goal_distance - camera_x) * tan(tilt)

(0.3274 m for the defaults). Focal lengths follow from the half-angles, fx = 128 / tan 35 deg
= 182.8 px and fy = 110 / tan 30 deg = 190.5 px: the pixels are not square, as on the paper's
video digitiser.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["BallImage", "CameraModel", "segment_ball", "DEFAULT_CAMERA"]


class BallImage(NamedTuple):
    """What colour segmentation reports about the ball.

    ``centroid`` is (x, y) in pixels (meaningless when not visible), ``area`` the number of
    ball pixels (a continuous area for the analytic model), ``visible`` whether any pixel is
    ball, and ``fully_in_view`` whether the whole ball image lies inside the frame.
    """

    centroid: tuple[float, float]
    area: float
    visible: bool
    fully_in_view: bool


_INVISIBLE = BallImage((0.0, 0.0), 0.0, False, False)


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera fixed on the robot, tilted down; see the module docstring."""

    width: int = 256
    height: int = 220
    half_angle_x_deg: float = 35.0
    half_angle_y_deg: float = 30.0
    tilt_deg: float = 23.5
    ball_radius: float = 0.11
    goal_distance: float = 0.5
    camera_x: float = 0.0
    near: float = 0.01
    far: float = 20.0
    # derived, filled in __post_init__
    fx: float = field(init=False)
    fy: float = field(init=False)
    cx: float = field(init=False)
    cy: float = field(init=False)
    camera_height: float = field(init=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "fx", (self.width / 2) / math.tan(math.radians(self.half_angle_x_deg)))
        s(self, "fy", (self.height / 2) / math.tan(math.radians(self.half_angle_y_deg)))
        s(self, "cx", self.width / 2)
        s(self, "cy", self.height / 2)
        tilt = math.radians(self.tilt_deg)
        s(self, "camera_height",
          self.ball_radius + (self.goal_distance - self.camera_x) * math.tan(tilt))

    # ---------------------------------------------------------------- extrinsics
    @property
    def position(self) -> NDArray[np.float64]:
        """Optical centre in the robot frame."""
        return np.array([self.camera_x, 0.0, self.camera_height])

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Rows are the camera axes (x right, y down, z optical) in robot coordinates."""
        t = math.radians(self.tilt_deg)
        c, s = math.cos(t), math.sin(t)
        return np.array([[0.0, -1.0, 0.0], [-s, 0.0, -c], [c, 0.0, -s]])

    @property
    def intrinsics(self) -> NDArray[np.float64]:
        """3x3 matrix K mapping camera-frame rays to homogeneous pixels."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def robot_to_camera(self, p_robot: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """A point (or (N, 3) points) from the robot frame to the camera frame."""
        p = np.asarray(p_robot, dtype=np.float64)
        return (p - self.position) @ self.rotation.T

    def project_point(self, p_robot: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixel (x, y) of a robot-frame point (or (N, 2) for (N, 3)); no visibility check."""
        c = self.robot_to_camera(p_robot)
        return np.stack([self.cx + self.fx * c[..., 0] / c[..., 2],
                         self.cy + self.fy * c[..., 1] / c[..., 2]], axis=-1)

    # ---------------------------------------------------------------- the ball
    def project_ball(self, ball_robot: Sequence[float] | NDArray[np.float64]) -> BallImage:
        """Centroid and area of the ball's image region, as segmentation would see it.

        ``ball_robot`` is the ball centre in the robot frame. Inside the frame the sphere
        images to an ellipse (the section of its tangent cone), whose centroid and area are
        computed in closed form; this centroid is not the projection of the ball centre, the
        difference reaches a few pixels near the image corners. When the ellipse crosses the
        image border, or the ball is so close to the image plane that its image is not an
        ellipse, the region is sampled at pixel centres exactly as the segmentation of a
        rendered frame counts pixels.
        """
        # Plain floats: this runs once per analytic step and numpy's per-call overhead on
        # 3-vectors would dominate the step cost.
        t = math.radians(self.tilt_deg)
        ct, st = math.cos(t), math.sin(t)
        dx = float(ball_robot[0]) - self.camera_x
        dy = float(ball_robot[1])
        dz = float(ball_robot[2]) - self.camera_height
        X = -dy
        Y = -st * dx - ct * dz
        Z = ct * dx - st * dz
        r = self.ball_radius
        if not Z - r <= self.far:  # beyond the far plane, or NaN (a broken simulation)
            return _INVISIBLE
        k = X * X + Y * Y + Z * Z - r * r
        if k <= 0.0:
            return self._rasterise((X, Y, Z), full=True)
        if Z <= r * 1.001:
            # The tangent cone reaches behind the camera: a hyperbola or parabola on the
            # image plane, or nothing. Only pixel sampling handles all of these.
            if Z <= -r:
                return _INVISIBLE
            return self._rasterise((X, Y, Z), full=True)
        # Conic Q(x, y) = A x^2 + 2B xy + C y^2 + 2D x + 2E y + F >= 0 on normalised
        # coordinates (x, y) = (X/Z, Y/Z) of the image plane.
        A = X * X - k
        B = X * Y
        C = Y * Y - k
        D = X * Z
        E = Y * Z
        F = Z * Z - k
        det2 = A * C - B * B
        x0 = (B * E - C * D) / det2
        y0 = (B * D - A * E) / det2
        s = D * x0 + E * y0 + F  # Q at the centre: the ellipse is (d^T S d <= s), S = -[[A,B],[B,C]]
        hw = math.sqrt(max(s * -C / det2, 0.0)) * self.fx
        hh = math.sqrt(max(s * -A / det2, 0.0)) * self.fy
        u0 = self.cx + self.fx * x0
        v0 = self.cy + self.fy * y0
        if u0 - hw >= 0.0 and u0 + hw <= self.width and v0 - hh >= 0.0 and v0 + hh <= self.height:
            area = math.pi * s / math.sqrt(det2) * self.fx * self.fy
            return BallImage((u0, v0), area, True, True)
        if u0 + hw <= 0.0 or u0 - hw >= self.width or v0 + hh <= 0.0 or v0 - hh >= self.height:
            return _INVISIBLE
        return self._rasterise((X, Y, Z), full=False, box=(u0 - hw, u0 + hw, v0 - hh, v0 + hh))

    def _rasterise(self, c: tuple[float, float, float], full: bool,
                   box: tuple[float, float, float, float] | None = None) -> BallImage:
        """Count pixel centres whose ray meets the sphere (camera-frame centre ``c``)."""
        if full or box is None:
            j0, j1, i0, i1 = 0, self.width, 0, self.height
        else:
            j0 = max(int(math.floor(box[0])), 0)
            j1 = min(int(math.ceil(box[1])) + 1, self.width)
            i0 = max(int(math.floor(box[2])), 0)
            i1 = min(int(math.ceil(box[3])) + 1, self.height)
            if j0 >= j1 or i0 >= i1:
                return _INVISIBLE
        u = np.arange(j0, j1, dtype=np.float64) + 0.5
        v = np.arange(i0, i1, dtype=np.float64) + 0.5
        x = ((u - self.cx) / self.fx)[None, :]
        y = ((v - self.cy) / self.fy)[:, None]
        X, Y, Z = c
        r = self.ball_radius
        dot = x * X + y * Y + Z
        k = X * X + Y * Y + Z * Z - r * r
        if k <= 0.0:
            mask = np.ones((i1 - i0, j1 - j0), dtype=bool)
        else:
            mask = (dot > 0.0) & (dot * dot >= (x * x + y * y + 1.0) * k)
        cols = mask.sum(axis=0)
        rows = mask.sum(axis=1)
        n = int(cols.sum())
        if n == 0:
            return _INVISIBLE
        centroid = (float(cols @ u) / n, float(rows @ v) / n)
        return BallImage(centroid, float(n), True, False)

    # ---------------------------------------------------------------- pybullet
    def view_matrix(self, base_position: Sequence[float], base_orientation: Sequence[float],
                    base_height: float = 0.0) -> list[float]:
        """pybullet (OpenGL, column-major) view matrix for a robot base pose in the world.

        ``base_height`` is the height of the base link's origin above the robot frame's
        origin (the wheel axle height), so the camera rides on the base link.
        """
        q = base_orientation
        R = _quat_matrix(q)
        offset = self.position - np.array([0.0, 0.0, base_height])
        eye = np.asarray(base_position, dtype=np.float64) + R @ offset
        cam = self.rotation @ R.T  # rows: camera axes in world coordinates
        gl = np.stack([cam[0], -cam[1], -cam[2]])  # OpenGL camera: x right, y up, looks down -z
        M = np.eye(4)
        M[:3, :3] = gl
        M[:3, 3] = -gl @ eye
        return [float(v) for v in M.T.reshape(-1)]

    def projection_matrix(self, pixel_centres: bool = True) -> list[float]:
        """pybullet (OpenGL, column-major) projection matrix matching the intrinsics.

        With ``pixel_centres=False`` this is ``computeProjectionMatrixFOV(2 * half_angle_y,
        tan(hx) / tan(hy), near, far)`` (that function takes the *vertical* angle; the aspect
        argument carries the non-square pixels). pybullet's TinyRenderer samples each pixel at
        its corner rather than its centre, which shifts the rendered ball by half a pixel in x
        and y against this model; ``pixel_centres=True`` (used by the env) moves the image by
        that half pixel so that rendered and analytic centroids agree.
        """
        n, f, W, H = self.near, self.far, self.width, self.height
        P = np.zeros((4, 4))
        P[0, 0] = 2 * self.fx / W
        P[0, 2] = 1 - 2 * self.cx / W
        P[1, 1] = 2 * self.fy / H
        P[1, 2] = 2 * self.cy / H - 1
        if pixel_centres:
            P[0, 2] += 1.0 / W
            P[1, 2] += 1.0 / H
        P[2, 2] = -(f + n) / (f - n)
        P[2, 3] = -2 * f * n / (f - n)
        P[3, 2] = -1.0
        return [float(v) for v in P.T.reshape(-1)]


def _quat_matrix(q: Sequence[float]) -> NDArray[np.float64]:
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


DEFAULT_CAMERA = CameraModel()


def segment_ball(rgb: NDArray[np.uint8]) -> BallImage:
    """Find the orange ball in an (H, W, 3) or (H, W, 4) uint8 image by its colour.

    A pixel is ball when red dominates strongly and green sits between (orange, not red
    or yellow): ``R >= 40``, ``G <= 0.8 R``, ``B <= 0.35 R`` and ``G >= 0.2 R``. These
    ratios survive the renderer's diffuse shading, which scales all three channels alike, and reject the grey
    floor, the blue robot, the black wheels and the sky. ``fully_in_view`` is true when no
    ball pixel touches the image border.
    """
    img = np.asarray(rgb)
    H, W = img.shape[:2]
    # one cheap test over the whole frame, R - G >= 8, which the full rule implies
    # (R >= 40 and G <= 0.8 R) and which the grey floor, white sky and blue robot fail;
    # the exact ratios then run on the few candidates only
    cand = np.flatnonzero(np.subtract(img[..., 0], img[..., 1], dtype=np.int16).ravel() >= 8)
    if cand.size == 0:
        return _INVISIBLE
    px = img.reshape(-1, img.shape[2])[cand]
    r = px[:, 0].astype(np.int16)
    g = px[:, 1].astype(np.int16)
    b = px[:, 2].astype(np.int16)
    # integer arithmetic: 5*G <= 4*R  <=>  G <= 0.8 R, etc.
    keep = (r >= 40) & (5 * g <= 4 * r) & (20 * b <= 7 * r) & (5 * g >= r)
    idx = cand[keep]
    n = int(idx.size)
    if n == 0:
        return _INVISIBLE
    rows, cols = np.divmod(idx, W)
    cx = float(cols.mean()) + 0.5
    cy = float(rows.mean()) + 0.5
    border = bool(cols.min() == 0 or cols.max() == W - 1 or rows.min() == 0 or rows.max() == H - 1)
    return BallImage((cx, cy), float(n), True, not border)
