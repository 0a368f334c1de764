"""The rendered camera of cvq/BallChase-v0: pybullet's TinyRenderer draws the robot camera's
frame and colour segmentation finds the ball in it (docs/environment.md, "Rendering only the
ball's window").

For the centroid observation :class:`RenderedCamera` renders only the window of the frame that
can hold the ball (:meth:`CameraModel.ball_window`: the bounding box of the ball's elliptical
image plus ``MARGIN`` pixels, clipped to the image), through the off-centre projection of that
sub-rectangle, and segments it in the frame's coordinates (:func:`segment_window`). The window
is rendered from a :class:`BallStage`, a window-less client holding the ball alone: nothing
else in the scene can change a ball pixel, and a pixel of the stage costs far less than one of
the scene. pybullet's sphere is a polyhedron inscribed in the sphere, so its image lies inside
the model's ellipse: a window with no ball pixel, or an ellipse wholly off the image
(:meth:`CameraModel.ball_out_of_sight`), proves the frame empty. TinyRenderer computes in
float32 and the window goes through another matrix, so a pixel on the ball's outline can come
out differently in the window than in the whole frame: the observation stays within a small
fraction of a pixel of the whole frame's (the tests bound it, ``bench/env.py`` measures it).

The stage's whole frame is rendered when the model predicts no window (an image that is not an
ellipse: the camera inside the ball, the ball reaching behind the camera's plane or beyond the
far plane) or a ball pixel lies on an inner edge of the window; :attr:`RenderedCamera.tally`
counts what the observations did. Images (``camera_image()``, the image observations,
``render()``) are whole frames of the scene.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from cvq._pybullet import pybullet
from cvq.envs.camera import BallImage, CameraModel, segment_ball, segment_window
from cvq.envs.sim import Sim

__all__ = ["BallStage", "RenderedCamera", "Tally"]

# the segmentation of a frame without the ball
_NO_BALL = segment_ball(np.full((1, 1, 4), 255, np.uint8))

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
        # the pose pybullet reported for the scene's ball: the same rendering transform
        self._place(pose[0], pose[1])
        return self.sim.image(width, height, view, projection)

    def close(self) -> None:
        self.sim.close()


@dataclass
class Tally:
    """How the observations of a :class:`RenderedCamera` were made, one count each."""

    #: the ball's window, rendered on the stage
    windows: int = 0
    #: the stage's whole frame: no window predicted, or a ball pixel on an inner edge
    whole_frames: int = 0
    #: nothing rendered: the camera model proves the ball out of sight
    unseen: int = 0
    #: the scene's whole frame (``windowed`` False)
    scene_frames: int = 0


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
        self.ball_asset = ball_asset
        self._stage: BallStage | None = None
        #: how the observations were made since construction (assign ``Tally()`` to restart)
        self.tally = Tally()

    def frame(self, view: Sequence[float]) -> NDArray[np.uint8]:
        """The whole RGBA frame of the scene seen through ``view``, shape (height, width, 4)."""
        return self.sim.image(self.size[0], self.size[1], view, self.projection)

    def observe(self, view: Sequence[float], ball_robot: Sequence[float],
                ball_pose: Pose) -> tuple[BallImage, NDArray[np.uint8] | None]:
        """The segmentation of the frame seen through ``view`` with the ball at ``ball_robot``
        (robot frame) and ``ball_pose`` (world, as pybullet reports it), and the whole RGBA
        frame of the scene if it was rendered (only when ``windowed`` is False)."""
        if not self.windowed:
            self.tally.scene_frames += 1
            rgba = self.frame(view)
            return segment_ball(rgba), rgba
        window = self.camera.ball_window(ball_robot, self.MARGIN)
        if window is None and self.camera.ball_out_of_sight(ball_robot, self.MARGIN):
            self.tally.unseen += 1
            return _NO_BALL, None
        stage = self._stage_at(ball_pose)
        if window is not None:
            rgba = stage(window.width, window.height, view, self.camera.window_projection(window))
            ball, edge = segment_window(rgba, window, self.size)
            if not edge:
                # no ball pixel on an inner edge: the window holds the ball's whole image, or
                # holding none of it proves the frame empty (the mesh images inside the
                # ellipse, which the window holds)
                self.tally.windows += 1
                return ball, None
        self.tally.whole_frames += 1
        return segment_ball(stage(*self.size, view, self.projection)), None

    def _stage_at(self, ball_pose: Pose) -> functools.partial[NDArray[np.uint8]]:
        """``image(width, height, view, projection)`` of the ball's stage with the ball at
        ``ball_pose``; the stage opens on first use."""
        if self._stage is None:
            self._stage = BallStage(self.ball_asset)
        return functools.partial(self._stage.image, pose=ball_pose)

    def close(self) -> None:
        """Close the stage, if one was opened (safe to call twice)."""
        if self._stage is not None:
            stage, self._stage = self._stage, None
            stage.close()
