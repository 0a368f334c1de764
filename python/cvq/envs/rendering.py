"""The rendered camera of cvq/BallChase-v0: pybullet's TinyRenderer draws the robot camera's
frame and colour segmentation finds the ball in it (docs/environment.md, "Rendering only the
ball's window", says why each rule holds and what the tests check).

For the centroid observation :class:`RenderedCamera` renders only the window of the frame that
can hold the ball (:meth:`CameraModel.ball_window`: the bounding box of the ball's elliptical
image plus ``MARGIN`` pixels, clipped to the image), through the off-centre projection of that
sub-rectangle, and segments it in the frame's coordinates (:func:`segment_window`). The window
is rendered from a :class:`BallStage`, a window-less client holding the ball alone: nothing
else in the scene can change a ball pixel, and a pixel of the stage costs far less than one of
the scene. pybullet's sphere is a polyhedron inscribed in the sphere, so its image lies inside
the model's ellipse: a window with no ball pixel, or an ellipse wholly off the image
(:meth:`CameraModel.ball_out_of_sight`), proves the frame empty.

TinyRenderer computes in float32 and the window goes through another matrix, so a pixel whose
sample point lies within the rounding of the ball's outline could fall on the other side of it
in the window. The core's model of the mesh (:meth:`CameraModel.outline_clearance`) says how
far every sample point lies from the edges that decide it; a window is trusted only when that
clearance is at least ``OUTLINE_TOLERANCE``, so the observation is the full frame's bit for bit.
The stage's whole frame is rendered when the model cannot tell (``"unpredicted"``: an image
that is not an ellipse, the ball near a clipping plane), a sample
point lies near the outline (``"outline"``) or a ball pixel lies on an inner edge of the window
(``"edge"``); :attr:`RenderedCamera.counts` counts what each observation did. Images
(``camera_image()``, the image observations, ``render()``) are whole frames of the scene.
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
    #: pixels by which the mesh model must decide every pixel of the frame (beyond what the
    #: model's own rounding of Bullet's mesh allows for) for a window to be trusted: about
    #: three times the largest offset measured between the model's outline and the renderer's
    #: (1.05e-4 px over 528 bisected outline crossings, docs/environment.md)
    OUTLINE_TOLERANCE = 3e-4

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
        #: windows are trusted only when the core's model of the ball's mesh decides every
        #: pixel (``OUTLINE_TOLERANCE``); False trusts every window whose inner edges hold no
        #: ball pixel, as 0.4's first windows did (about one exploring frame in 3,300 then
        #: differs from the whole frame by a pixel): a check of the window's own rules
        self.guard = True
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
            if self.camera.ball_out_of_sight(ball_robot, self.MARGIN):
                self.counts["out of sight"] += 1
                return _NO_BALL, None
            reason = "unpredicted"
        elif (doubt := self._doubt(view, ball_pose)) is not None:
            reason = doubt
        else:
            rgba = image(window.width, window.height, view, self.camera.window_projection(window))
            ball, edge = segment_window(rgba, window, self.size)
            if not edge:
                # no ball pixel on an inner edge: the window holds the ball's whole image, or
                # holding none of it proves the frame empty (the mesh images inside the
                # ellipse, which the window holds)
                self.counts[("window" if ball.fully_in_view else "window (cut)")
                            if ball.visible else "empty window"] += 1
                return ball, None
            reason = "edge"
        self.counts[reason] += 1
        return segment_ball(image(*self.size, view, self.projection)), None

    def _doubt(self, view: Sequence[float], ball_pose: Pose) -> str | None:
        """Why the window cannot be trusted to fill the whole frame's pixels, or None: the
        model cannot tell (``"unpredicted"``), or a sample point lies within the rounding of an
        edge (``"outline"``: float32 could fill it in the window and not in the whole frame, or
        the other way)."""
        if not self.guard:
            return None
        clearance = self.camera.outline_clearance(view, ball_pose, self.OUTLINE_TOLERANCE)
        if clearance is None:
            return "unpredicted"
        return "outline" if clearance < self.OUTLINE_TOLERANCE else None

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
