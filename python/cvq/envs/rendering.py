"""The rendered camera of cvq/BallChase-v0: pybullet's TinyRenderer draws the robot camera's
frame and colour segmentation finds the ball in it.

The observation needs only the ball's pixels, and a TinyRenderer frame costs in proportion to
its pixels, so when the centroid is all that is asked for, :class:`RenderedCamera` renders only
the window of the frame that can hold the ball (as the Hitachi IP5000 of the paper tracked the
ball in a window). The window comes from the camera model: the bounding box of the ball's
elliptical image at the current pose (:meth:`CameraModel.ball_window`), widened by
``MARGIN`` pixels and clipped to the image. pybullet renders it at its own size through the
off-centre projection of that sub-rectangle (:meth:`CameraModel.window_projection`), and the
segmentation counts its pixels in the frame's coordinates (:func:`segment_window`). With whole
pixel corners TinyRenderer gives the pixels of the full frame's crop up to float32 rounding:
a shade may differ by one unit, and, rarely, a pixel on the ball's outline may flip between
ball and floor. The centroid, area, visibility and ``fully_in_view`` are the full frame's on
every pose the tests try, but not on every frame: over the reproduction's rendered batch runs
(60,000 frames, mostly with the large ball at the goal) some frames differ by one pixel of
area, which moves final centroids by about 3e-4 px (success counts unchanged).

The window is rendered from a stage of its own (:class:`BallStage`): a window-less pybullet
client holding the ball alone, placed at the ball's pose before every observation. Nothing else
in the scene can change a ball pixel: the robot's parts never enter the camera's view (they sit
below and behind its field of view, rigidly, on the body that carries the camera) and the floor
lies behind every visible point of the ball (a ray from the camera, above the floor, reaches
the ball's visible surface before it could reach the floor). The ball's pixels are then the
full scene's, bit for bit (the same triangles through the same matrices), while a pixel of the
full scene costs TinyRenderer far more than one of the stage: the floor's two triangles cover
every pixel and cross the camera's plane, so each pixel is clipped, shaded and tested again
under them, and the robot's ~450 triangles go through the vertex shader at every call
(measured: a window of the goal ball 2.6 -> 0.9 ms, a 32 x 32 window 0.52 -> 0.20 ms, the whole
frame 14 -> 2 ms; docs/environment.md "Speed"). Images (``camera_image()``, the image
observations, ``render()``) are rendered from the full scene.

The window is trusted only when nothing could lie outside it; otherwise the stage's whole frame
is rendered (the reasons are counted in :attr:`RenderedCamera.counts`):

* ``"unpredicted"``: the model does not see the ball, or its image is not an ellipse (the
  camera inside the ball, the ball reaching behind the camera's plane);
* ``"edge"``: a ball pixel lies on an edge of the window inside the image (the ball may go on
  beyond it);
* ``"missed"``: no ball pixel in the window.

The ball's image is one convex region (minus anything in front of it), so a window whose
edges hold no ball pixel while its inside holds some contains all of it. A ball cut by the
image border is windowed too: its window is clipped to the image, and an edge of the window on
the image border is the border itself (a ball pixel there makes ``fully_in_view`` false, as in
the full frame). Balls cut by the border are about one frame in eight of random exploration;
rendering those whole would cost more than all the windows together. Windows of cut balls
are counted as ``"window (cut)"``.
"""
from __future__ import annotations

import functools
from collections import Counter
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from cvq._pybullet import pybullet
from cvq.envs.camera import BallImage, CameraModel, segment_ball, segment_window
from cvq.envs.sim import Sim

__all__ = ["BallStage", "RenderedCamera"]

#: a body's pose in the world as pybullet reports it: position, quaternion (x, y, z, w)
Pose = tuple[Sequence[float], Sequence[float]]


class BallStage:
    """The ball alone in a window-less pybullet client of its own (``asset``, the URDF the
    task loads), posed by :meth:`image` where the scene's ball is: what the windowed
    observation renders. Its physics never runs."""

    def __init__(self, asset: str) -> None:
        self.sim = Sim(False, time_step=1.0, substeps=1, solver_iterations=1)
        self.ball = self.sim.load(asset)
        self._place = functools.partial(pybullet.resetBasePositionAndOrientation, self.ball,
                                        physicsClientId=self.sim.require()._client)

    def image(self, width: int, height: int, view: Sequence[float],
              projection: Sequence[float], pose: Pose) -> NDArray[np.uint8]:
        """:meth:`Sim.image` of the ball alone at ``pose``."""
        # the pose pybullet reported for the scene's ball: the same rendering transform, bit
        # for bit (the tests compare the pixels with the scene's)
        self._place(pose[0], pose[1])
        return self.sim.image(width, height, view, projection)

    def close(self) -> None:
        self.sim.close()


class RenderedCamera:
    """Renders the robot camera of ``sim`` with the intrinsics of ``camera`` and segments the
    ball: the whole frame of the scene (:meth:`frame`), or only the window that can hold the
    ball, from a :class:`BallStage` of ``ball_asset`` opened on first use (:meth:`observe`).
    ``windowed = False`` makes :meth:`observe` render every frame of the scene whole."""

    #: pixels added around the ball's predicted bounding box: the rendered and the predicted
    #: centroids agree within 1 px, and the renderer draws the sphere a little smaller
    MARGIN = 2.0

    def __init__(self, sim: Sim, camera: CameraModel, ball_asset: str) -> None:
        self.sim = sim
        self.camera = camera
        self.projection = camera.projection_matrix()
        self.size = (camera.width, camera.height)
        self.windowed = True
        #: windows (and the whole frames that stand in for them) render the ball alone on its
        #: stage; False renders them from the scene, as cvq 0.3.0 did (a check, and the
        #: benchmark's before)
        self.ball_alone = True
        self.ball_asset = ball_asset
        self._stage: BallStage | None = None
        #: how each observation was made: "window", or the reason the whole frame was needed
        self.counts: Counter[str] = Counter()

    def frame(self, view: Sequence[float]) -> NDArray[np.uint8]:
        """The whole RGBA frame of the scene seen through ``view``, shape (height, width, 4)."""
        return self.sim.image(self.size[0], self.size[1], view, self.projection)

    def observe(self, view: Sequence[float], ball_robot: Sequence[float],
                ball_pose: Pose) -> tuple[BallImage, NDArray[np.uint8] | None]:
        """The segmentation of the frame seen through ``view`` with the ball at ``ball_robot``
        (robot frame) and ``ball_pose`` (world, as pybullet reports it), and the whole RGBA
        frame of the scene if it was rendered (only when ``windowed`` is False)."""
        if not self.windowed:
            self.counts["off"] += 1
            rgba = self.frame(view)
            return segment_ball(rgba), rgba
        image = self._image_of_the_ball(ball_pose)
        window = self.camera.ball_window(ball_robot, self.MARGIN)
        if window is None:
            reason = "unpredicted"
        else:
            rgba = image(window.width, window.height, view, self.camera.window_projection(window))
            ball, edge = segment_window(rgba, window, self.size)
            if not edge and ball.visible:
                self.counts["window" if ball.fully_in_view else "window (cut)"] += 1
                return ball, None
            reason = "edge" if edge else "missed"
        self.counts[reason] += 1
        return segment_ball(image(*self.size, view, self.projection)), None

    def _image_of_the_ball(self, ball_pose: Pose) -> Callable[..., NDArray[np.uint8]]:
        """``image(width, height, view, projection)`` of the ball's stage with the ball at
        ``ball_pose`` (of the scene when ``ball_alone`` is False)."""
        if not self.ball_alone:
            return self.sim.image
        if self._stage is None:
            self._stage = BallStage(self.ball_asset)
        return functools.partial(self._stage.image, pose=ball_pose)

    def close(self) -> None:
        """Close the stage, if one was opened (safe to call twice)."""
        if self._stage is not None:
            stage, self._stage = self._stage, None
            stage.close()
