"""The robot's camera: one pinhole model shared by the rendered and the analytic pipeline.

The geometry lives in the Rust core (``cvq._core.Camera``, on nalgebra); this module is its
typed Python face. Frames used throughout:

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

pybullet's TinyRenderer samples each pixel at its corner rather than its centre, which shifts
a rendered image by half a pixel against this model; the env's projection matrix
(``projection_matrix(pixel_centres=True)``) moves it back.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import NamedTuple, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cvq import _core
from cvq._core import ball_in_robot_frame, ground_point, planar_to_world

__all__ = ["BallImage", "CameraModel", "GoalImage", "Window", "segment_ball", "segment_goal",
           "segment_window",
           "DEFAULT_CAMERA", "ball_in_robot_frame", "ground_point", "planar_to_world"]

_Vec3 = Union[Sequence[float], NDArray[np.floating]]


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


class GoalImage(NamedTuple):
    """What colour segmentation reports about the goal's panel: ``centroid`` (x, y) px
    (meaningless when not visible), ``area`` px, ``width`` (its extent along the image's x
    axis, px), ``visible`` and ``fully_in_view``."""

    centroid: tuple[float, float]
    area: float
    width: float
    visible: bool
    fully_in_view: bool


class Window(NamedTuple):
    """A window of the image in whole pixels: columns ``x0 .. x0 + width``, rows
    ``y0 .. y0 + height``; ``inside`` tells whether the ball's whole ellipse lies in the image
    (:meth:`CameraModel.ball_window`)."""

    x0: int
    y0: int
    width: int
    height: int
    inside: bool = True


# the Rust core returns plain tuples in BallImage's field order
_ball_image = BallImage._make

# the defaults of the Rust core's camera: the paper's (see the module docstring)
_PAPER = _core.Camera()


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera fixed on the robot, tilted down; see the module docstring.

    Fields (defaults: the paper's camera): ``width`` x ``height`` pixels (256 x 220),
    ``half_angle_x_deg`` and ``half_angle_y_deg`` (35, 30), ``tilt_deg`` below the horizon
    (23.5), ``ball_radius`` (0.11 m), ``goal_distance`` at which the ball images at the centre
    (0.5 m), ``camera_x`` ahead of the robot's centre (0 m), clipping planes ``near`` and
    ``far`` (0.01 m, 20 m; a ball beyond ``far`` is not seen). Derived: ``fx``, ``fy``,
    ``cx``, ``cy`` (pixels) and ``camera_height`` (m). A value out of range raises
    ``ValueError`` naming it. ``core`` is the Rust camera that does the work.
    """

    width: int = _PAPER.width
    height: int = _PAPER.height
    half_angle_x_deg: float = _PAPER.half_angle_x_deg
    half_angle_y_deg: float = _PAPER.half_angle_y_deg
    tilt_deg: float = _PAPER.tilt_deg
    ball_radius: float = _PAPER.ball_radius
    goal_distance: float = _PAPER.goal_distance
    camera_x: float = _PAPER.camera_x
    near: float = _PAPER.near
    far: float = _PAPER.far
    # derived, filled in __post_init__
    fx: float = field(init=False)
    fy: float = field(init=False)
    cx: float = field(init=False)
    cy: float = field(init=False)
    camera_height: float = field(init=False)
    core: _core.Camera = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        core = _core.Camera(**{f.name: getattr(self, f.name) for f in fields(self) if f.init})
        object.__setattr__(self, "core", core)
        for name in ("fx", "fy", "cx", "cy", "camera_height"):
            object.__setattr__(self, name, getattr(core, name))

    # ---------------------------------------------------------------- extrinsics
    @property
    def position(self) -> NDArray[np.float64]:
        """Optical centre in the robot frame, shape (3,)."""
        return self.core.position

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Rows are the camera axes (x right, y down, z optical) in robot coordinates."""
        return self.core.rotation

    @property
    def intrinsics(self) -> NDArray[np.float64]:
        """3x3 matrix K mapping camera-frame rays to homogeneous pixels."""
        return self.core.intrinsics

    def robot_to_camera(self, p_robot: ArrayLike) -> NDArray[np.float64]:
        """A point (3,) (or points (N, 3)) from the robot frame to the camera frame."""
        return self.core.robot_to_camera(p_robot)

    def project_point(self, p_robot: ArrayLike) -> NDArray[np.float64]:
        """Pixel (x, y) of a robot-frame point (or (N, 2) for (N, 3)); no visibility check."""
        return self.core.project_point(p_robot)

    # ---------------------------------------------------------------- the ball
    def project_ball(self, ball_robot: _Vec3) -> BallImage:
        """Centroid and area of the ball's image region, as segmentation would see it.

        ``ball_robot`` is the ball centre in the robot frame. Inside the frame the sphere
        images to an ellipse (the section of its tangent cone), whose centroid and area are
        computed in closed form; this centroid is not the projection of the ball centre, the
        difference reaches a few pixels near the image corners. When the ellipse crosses the
        image border, or the ball is so close to the image plane that its image is not an
        ellipse, the region is sampled at pixel centres exactly as the segmentation of a
        rendered frame counts pixels (:meth:`rasterise`). A ball behind the camera, beyond the
        far plane or at a NaN position is not visible.
        """
        return _ball_image(self.core.project_ball(ball_robot))

    def rasterise(self, ball_camera: _Vec3,
                  box: tuple[float, float, float, float] | None = None) -> BallImage:
        """The ball region sampled at pixel centres: the pixels whose central ray meets the
        ball, whose centre ``ball_camera`` is given in the *camera* frame
        (:meth:`robot_to_camera`). Only pixels inside ``box`` = (u_min, u_max, v_min, v_max)
        are visited (the whole image when None). ``fully_in_view`` is always False: this is
        how :meth:`project_ball` handles a ball cut by the border; it also serves to check the
        closed form against pixel counting.
        """
        return _ball_image(self.core.rasterise(ball_camera, box))

    def ball_window(self, ball_robot: _Vec3, margin: float = 2.0) -> Window | None:
        """The window sure to hold every pixel of the ball (centre ``ball_robot`` in the robot
        frame): the bounding box of its elliptical image (:meth:`project_ball`'s closed form)
        widened by ``margin`` pixels, rounded out to whole pixels and clipped to the image.
        None when the ball is not seen or its image is not an ellipse (the camera inside the
        ball, or the ball reaching behind the camera's plane)."""
        w = self.core.ball_window(ball_robot, margin)
        return None if w is None else Window(*w)

    def ball_out_of_sight(self, ball_robot: _Vec3, margin: float = 2.0) -> bool:
        """Whether a frame rendered with a mesh inscribed in the ball's sphere (pybullet's) is
        sure to hold no pixel of the ball: wholly behind the camera's plane, or its ellipse
        widened by ``margin`` pixels wholly outside the image. False whenever only a rendered
        frame can tell (an image that is not an ellipse, a ball beyond the far plane)."""
        return self.core.ball_out_of_sight(ball_robot, margin)

    # ---------------------------------------------------------------- the goal
    def project_panel(self, base_position: _Vec3, base_rotation: Sequence[float],
                      corners_world: Sequence[_Vec3], base_height: float = 0.0) -> GoalImage:
        """The image of the planar polygon ``corners_world`` (the goal's panel, world frame)
        seen from the robot's base pose (position, row-major rotation matrix) and
        ``base_height``: projected to a polygon, clipped to the image, its area centroid, area
        and width, as segmentation of an unobstructed rendered frame would see it."""
        return GoalImage._make(self.core.project_panel(base_position, base_rotation,
                                                       corners_world, base_height))

    # ---------------------------------------------------------------- pybullet
    def view_matrix(self, base_position: _Vec3, base_orientation: Sequence[float],
                    base_height: float = 0.0) -> list[float]:
        """pybullet (OpenGL, column-major) view matrix for a robot base pose in the world.

        ``base_orientation`` is the base's quaternion (x, y, z, w) as pybullet reports it;
        ``base_height`` is the height of the base link's origin above the robot frame's
        origin (the wheel axle height), so the camera rides on the base link.
        """
        from cvq._pybullet import pybullet  # imported quietly; the env passes matrices itself

        return self.core.view_matrix(base_position,
                                     pybullet.getMatrixFromQuaternion(base_orientation),
                                     base_height)

    def projection_matrix(self, pixel_centres: bool = True) -> list[float]:
        """pybullet (OpenGL, column-major) projection matrix matching the intrinsics.

        With ``pixel_centres=False`` this is ``computeProjectionMatrixFOV(2 * half_angle_y,
        tan(hx) / tan(hy), near, far)`` (that function takes the *vertical* angle; the aspect
        argument carries the non-square pixels). pybullet's TinyRenderer samples each pixel at
        its corner rather than its centre, which shifts the rendered ball by half a pixel in x
        and y against this model; ``pixel_centres=True`` (used by the env) moves the image by
        that half pixel so that rendered and analytic centroids agree.
        """
        return self.core.projection_matrix(pixel_centres)

    def window_projection(self, window: Window, pixel_centres: bool = True) -> list[float]:
        """pybullet projection matrix that renders only ``window`` of the image, at the
        window's own size: :meth:`projection_matrix` pre-multiplied by the scale and shift of
        the window's part of normalised device coordinates (an off-centre projection)."""
        return self.core.window_projection(window[:4], pixel_centres)


DEFAULT_CAMERA = CameraModel()


def segment_ball(rgb: ArrayLike) -> BallImage:
    """Find the orange ball in an (H, W, 3) or (H, W, 4) uint8 image by its colour.

    A pixel is ball when red dominates strongly and green sits between (orange, not red
    or yellow): ``R >= 40``, ``G <= 0.8 R``, ``B <= 0.35 R`` and ``G >= 0.2 R`` (in integer
    arithmetic). These ratios survive the renderer's diffuse shading, which scales all three
    channels alike, and reject the grey floor, the blue robot, the black wheels and the sky.
    The centroid is (mean column + 0.5, mean row + 0.5) of the ball pixels; ``fully_in_view``
    is true when no ball pixel touches the image border. A numpy array is read in place,
    whatever its strides; anything else is converted to uint8 first. Raises ``TypeError`` for
    an array that is not uint8 and ``ValueError`` for a wrong number of channels.
    """
    img = rgb if isinstance(rgb, np.ndarray) else np.asarray(rgb, dtype=np.uint8)
    return _ball_image(_core.segment_ball(img))


def segment_window(rgb: NDArray[np.uint8], window: Window,
                   frame: tuple[int, int]) -> tuple[BallImage, bool]:
    """:func:`segment_ball` of a whole ``frame`` = (width, height) image, from its ``window``
    alone: the same numbers in the frame's coordinates when every ball pixel lies in the
    window, and whether a ball pixel touches an edge of the window inside the frame (then
    only the whole frame can tell)."""
    ball, edge = _core.segment_window(rgb, window[:4], frame)
    return _ball_image(ball), edge


#: no pixel of the goal
NO_GOAL = GoalImage((0.0, 0.0), 0.0, 0.0, False, False)


def segment_goal(rgb: NDArray[np.uint8]) -> GoalImage:
    """Find the yellow goal panel in an (H, W, 3) or (H, W, 4) uint8 image by its colour.

    A pixel is goal when red and green are strong and close and blue is weak: ``R >= 40``,
    ``0.75 R <= G <= 1.15 R``, ``B <= 0.35 R`` (integer arithmetic). The orange ball has
    G about 0.45 R, the floor and the sky B about R: both far from the rule's edges, under any
    shading that scales the channels alike. The centroid is (mean column + 0.5, mean row +
    0.5) of the goal pixels, the width the span of their columns, ``fully_in_view`` true when
    none touches the image border.
    """
    img = np.asarray(rgb)
    if img.dtype != np.uint8:
        raise TypeError(f"rgb must be a uint8 image, got dtype {img.dtype}")
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"rgb must have shape (H, W, 3) or (H, W, 4), got {img.shape}")
    r, g, b = (img[..., k].astype(np.int32) for k in range(3))
    mask = (r >= 40) & (20 * g >= 15 * r) & (20 * g <= 23 * r) & (20 * b <= 7 * r)
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return NO_GOAL
    h, w = mask.shape
    border = bool(rows.min() == 0 or cols.min() == 0 or rows.max() == h - 1
                  or cols.max() == w - 1)
    return GoalImage((float(cols.mean()) + 0.5, float(rows.mean()) + 0.5), float(rows.size),
                     float(cols.max() + 1 - cols.min()), True, not border)
