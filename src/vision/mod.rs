//! The robot's camera (paper section 4.1): one pinhole model shared by the rendered and the
//! analytic pipeline of the BallChase env.
//!
//! Frames:
//! * robot frame: origin on the floor under the robot's centre (midpoint of the wheel axle),
//!   x forward, y left, z up, metres;
//! * camera frame (OpenCV convention): z along the optical axis, x to the right, y down;
//! * image: continuous pixel coordinates, x (column) to the right and y (row) down, the
//!   top-left corner of the image at (0, 0); pixel (row i, column j) covers
//!   [j, j+1) x [i, i+1) and is sampled at its centre (j + 0.5, i + 0.5).
//!
//! The paper's visual angles (35 degrees horizontal, 30 vertical) are read as half-angles: read
//! as full angles a ball 3 m away could not be in view while a ball 0.5 m away sits at the image
//! centre. The principal point is the image centre, so "ball at the image centre" is the ball
//! centre on the optical axis, which fixes the camera height:
//! `height = ball_radius + (goal_distance - camera_x) * tan(tilt)`.
//!
//! By concept: `optics` (the design values, intrinsics and pose: [`Camera`]), `sphere` (the
//! ball's elliptical image and pixel sampling), `window` (the part of the frame that can hold
//! the ball), `matrices` (pybullet's view and projection matrices, the robot and world
//! frames), `segment` (colour segmentation of rendered frames) and `goal` (the goal's panel, a
//! planar polygon, clipped and projected). A few formulas keep a fixed
//! order of operations, so that seeded episodes give the same observations bit for bit; the
//! comments say where.

mod goal;
mod matrices;
mod optics;
mod segment;
mod sphere;
#[cfg(test)]
mod testing;
mod window;

pub use goal::PanelImage;
pub use matrices::{ball_in_robot_frame, ground_point, planar_to_world};
pub use optics::{Camera, CameraParams, MAX_SIDE};
pub use segment::{segment_ball, segment_window};
pub use sphere::{BallImage, PixelBox};
pub use window::Window;
