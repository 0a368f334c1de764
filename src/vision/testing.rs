//! What the unit tests of the camera share: the paper's camera, a finer one, balls on the
//! floor.

use nalgebra::{Point2, Point3};

use super::{ground_point, Camera, CameraParams};

/// The paper's camera.
pub fn cam() -> Camera {
    Camera::new(CameraParams::default()).unwrap()
}

/// The paper's camera sampled `factor` times finer: same angles, more pixels.
pub fn fine(factor: i64) -> Camera {
    Camera::new(CameraParams {
        width: 256 * factor,
        height: 220 * factor,
        ..CameraParams::default()
    })
    .unwrap()
}

/// A floor-level ball `distance` m from the robot's centre, `bearing` degrees left.
pub fn ball_at(distance: f64, bearing: f64) -> Point3<f64> {
    let g = ground_point(&Point2::origin(), 0.0, distance, bearing);
    Point3::new(g.x, g.y, 0.11)
}

/// Whether `a` is within `tol` of `b`.
pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}
