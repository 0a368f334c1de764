//! The renderer's matrices and the frames around the camera: pybullet's (OpenGL) view and
//! projection matrices for the camera on the robot, the off-centre projection of a window,
//! and the robot frame against the world's.

use nalgebra::{
    IsometryMatrix3, Matrix3, Matrix4, Point2, Point3, Rotation2, Rotation3, Translation3, Vector2,
    Vector3,
};

use super::{Camera, Window};
use crate::error::Result;

/// The OpenGL camera (x right, y up, looking down -z) in the OpenCV camera frame: a half turn
/// about x, written exactly (from_axis_angle(pi) would leave 1e-16 residues).
fn gl_in_cv() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)))
}

/// A pose in the world from pybullet's base position and its rotation matrix
/// (`getMatrixFromQuaternion`, row-major).
fn world_from(position: &Point3<f64>, rotation: &Matrix3<f64>) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::from(position.coords),
        Rotation3::from_matrix_unchecked(*rotation),
    )
}

impl Camera {
    /// The view matrix handed to pybullet's renderer (OpenGL camera, column-major) for a robot
    /// base pose in the world: `base_rotation` is pybullet's `getMatrixFromQuaternion` of the
    /// base orientation, and `base_height` the height of the base link's origin above the robot
    /// frame's origin (the wheel axle height), so the camera rides on the base link.
    pub fn view_matrix(
        &self,
        base_position: &Point3<f64>,
        base_rotation: &Matrix3<f64>,
        base_height: f64,
    ) -> Matrix4<f64> {
        let base_from_robot = IsometryMatrix3::translation(0.0, 0.0, -base_height);
        let world_from_gl =
            world_from(base_position, base_rotation) * base_from_robot * self.pose * gl_in_cv();
        world_from_gl.inverse().to_homogeneous()
    }

    /// The projection matrix handed to pybullet's renderer (OpenGL, column-major) matching the
    /// intrinsics.
    ///
    /// With `pixel_centres = false` this is pybullet's `computeProjectionMatrixFOV(2 *
    /// half_angle_y, tan(hx) / tan(hy), near, far)`. pybullet's TinyRenderer samples each pixel
    /// at its corner rather than its centre, which shifts the rendered ball by half a pixel in x
    /// and y against this model; `pixel_centres = true` (used by the env) moves the image by
    /// that half pixel so that rendered and analytic centroids agree.
    pub fn projection_matrix(&self, pixel_centres: bool) -> Matrix4<f64> {
        let (n, f) = (self.params.near, self.params.far);
        let (w, h) = (self.width as f64, self.height as f64);
        let shift = if pixel_centres { 1.0 } else { 0.0 };
        let mut p = Matrix4::zeros();
        p[(0, 0)] = 2.0 * self.fx() / w;
        p[(0, 2)] = 1.0 - 2.0 * self.cx() / w + shift / w;
        p[(1, 1)] = 2.0 * self.fy() / h;
        p[(1, 2)] = 2.0 * self.cy() / h - 1.0 + shift / h;
        p[(2, 2)] = -(f + n) / (f - n);
        p[(2, 3)] = -2.0 * f * n / (f - n);
        p[(3, 2)] = -1.0;
        p
    }

    /// The projection matrix that renders only `window` of the image, at its own size
    /// (`window.width` x `window.height` pixels): the off-centre projection of that
    /// sub-rectangle, the full projection pre-multiplied by the scale and shift that map the
    /// window's part of normalised device coordinates onto [-1, 1] x [-1, 1].
    pub fn window_projection(&self, window: &Window, pixel_centres: bool) -> Result<Matrix4<f64>> {
        window.check(self.width, self.height)?;
        let (w, h) = (self.width as f64, self.height as f64);
        // the window's edges in normalised device coordinates (OpenGL's y is up)
        let l = 2.0 * window.x0 as f64 / w - 1.0;
        let r = 2.0 * (window.x0 + window.width) as f64 / w - 1.0;
        let t = 1.0 - 2.0 * window.y0 as f64 / h;
        let b = 1.0 - 2.0 * (window.y0 + window.height) as f64 / h;
        let mut s = Matrix4::identity();
        s[(0, 0)] = 2.0 / (r - l);
        s[(0, 3)] = -(r + l) / (r - l);
        s[(1, 1)] = 2.0 / (t - b);
        s[(1, 3)] = -(t + b) / (t - b);
        Ok(s * self.projection_matrix(pixel_centres))
    }
}

/// The ball centre in the robot frame (x forward, y left, z up from the floor) from the world
/// poses pybullet reports: the base link's position and rotation matrix
/// (`getMatrixFromQuaternion`, row-major) and the ball's position. `base_height` is the height
/// of the base link's origin above the robot frame's origin.
pub fn ball_in_robot_frame(
    base_position: &Point3<f64>,
    base_rotation: &Matrix3<f64>,
    ball_position: &Point3<f64>,
    base_height: f64,
) -> Point3<f64> {
    // R^T (ball - base), then up by the base height: a fixed order (see the module docs)
    world_from(base_position, base_rotation).inverse_transform_point(ball_position)
        + Vector3::new(0.0, 0.0, base_height)
}

/// A planar vector given in a frame whose heading is `heading` (radians), in world axes.
pub fn planar_to_world(heading: f64, v: &Vector2<f64>) -> Vector2<f64> {
    Rotation2::new(heading) * v
}

/// The floor point `distance` m from `origin` at `bearing_deg` degrees to the left of
/// `heading` (radians; negative bearings to the right).
pub fn ground_point(
    origin: &Point2<f64>,
    heading: f64,
    distance: f64,
    bearing_deg: f64,
) -> Point2<f64> {
    origin
        + planar_to_world(
            heading + bearing_deg.to_radians(),
            &Vector2::new(distance, 0.0),
        )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{ball_at, cam, close};
    use proptest::prelude::*;

    #[test]
    fn projection_matrix_by_hand() {
        // 2 fx / W = 1 / tan 35 deg, 2 fy / H = 1 / tan 30 deg; the principal point at the
        // centre gives no offset unless shifted by half a pixel: 1/W and 1/H
        let c = cam();
        let p = c.projection_matrix(false);
        assert!(close(p[(0, 0)], 1.0 / 35f64.to_radians().tan(), 1e-12));
        assert!(close(p[(1, 1)], 3f64.sqrt(), 1e-12));
        assert_eq!(
            (p[(0, 2)], p[(1, 2)], p[(3, 2)], p[(3, 3)]),
            (0.0, 0.0, -1.0, 0.0)
        );
        assert!(close(p[(2, 2)], -20.01 / 19.99, 1e-12));
        assert!(close(p[(2, 3)], -0.4 / 19.99, 1e-12));
        let q = c.projection_matrix(true);
        assert_eq!((q[(0, 2)], q[(1, 2)]), (1.0 / 256.0, 1.0 / 220.0));
    }

    #[test]
    fn view_matrix_of_a_pure_yaw_pose() {
        // Base at (1, -2, 0.05) turned 90 deg left, base_height 0.05: the eye is straight
        // above at the camera height h. The robot faces +y, so the camera's right is +x, its
        // OpenGL up is (0, s, c) and its backward axis (0, -c, s). The view matrix has these
        // as rows and -row . eye as translation: (-1, -(s (-2) + c h), c (-2) - s h).
        let c = cam();
        let (s, co) = 23.5f64.to_radians().sin_cos();
        let h = c.camera_height();
        let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let v = c.view_matrix(&Point3::new(1.0, -2.0, 0.05), yaw.matrix(), 0.05);
        #[rustfmt::skip]
        let want = Matrix4::new(
            1.0, 0.0, 0.0, -1.0,
            0.0, s, co, 2.0 * s - co * h,
            0.0, -co, s, -2.0 * co - s * h,
            0.0, 0.0, 0.0, 1.0,
        );
        assert!((v - want).abs().max() < 1e-12, "{}", v);
    }

    #[test]
    fn ball_in_robot_frame_by_hand() {
        // base at (1, 2, 0.05) facing +y (yaw 90 deg): a ball at (1, 3, 0.11) is 1 m ahead,
        // at height 0.11 - 0.05 + 0.05
        let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let b = ball_in_robot_frame(
            &Point3::new(1.0, 2.0, 0.05),
            yaw.matrix(),
            &Point3::new(1.0, 3.0, 0.11),
            0.05,
        );
        assert!((b - Point3::new(1.0, 0.0, 0.11)).norm() < 1e-15, "{}", b);
        // a robot-frame velocity (1, 0) of a robot heading 90 deg is world (0, 1)
        let v = planar_to_world(std::f64::consts::FRAC_PI_2, &Vector2::new(1.0, 0.0));
        assert!((v - Vector2::new(0.0, 1.0)).norm() < 1e-15);
        // 2 m at 30 deg left of a heading of 60 deg: straight along +y
        let g = ground_point(&Point2::new(1.0, 1.0), 60f64.to_radians(), 2.0, 30.0);
        assert!((g - Point2::new(1.0, 3.0)).norm() < 1e-15);
    }

    #[test]
    fn window_projection_by_hand() {
        // the whole image is the identity window; the right half of the image has
        // l = 0, r = 1: x_ndc' = 2 x_ndc - 1, and the top half t = 1, b = 0: y' = 2 y - 1
        let c = cam();
        let whole = Window::from_corner(0, 0, 256, 220).unwrap();
        let p = c.projection_matrix(true);
        assert_eq!(c.window_projection(&whole, true).unwrap(), p);
        let right_top = Window::from_corner(128, 0, 128, 110).unwrap();
        let q = c.window_projection(&right_top, true).unwrap();
        let v = nalgebra::Vector4::new(0.3, -0.2, -1.5, 1.0);
        let (a, b) = (p * v, q * v);
        assert!(close(b.x / b.w, 2.0 * a.x / a.w - 1.0, 1e-12));
        assert!(close(b.y / b.w, 2.0 * a.y / a.w - 1.0, 1e-12));
        assert_eq!((b.z, b.w), (a.z, a.w));
        // windows outside the image, empty or negative are refused, naming the window
        for (x0, y0, w, h) in [
            (200, 0, 57, 10),
            (0, 0, 0, 5),
            (0, 215, 5, 6),
            (-1, 0, 5, 5),
        ] {
            let e = Window::from_corner(x0, y0, w, h)
                .and_then(|win| c.window_projection(&win, true))
                .unwrap_err();
            assert_eq!(e.arg, "window");
        }
    }

    proptest! {
        #[test]
        fn view_and_projection_agree_with_project_point(
            x in -5f64..5.0, y in -5f64..5.0, yaw in -3.2f64..3.2,
            d in 0.5f64..5.0, b in -30f64..30.0,
        ) {
            // a robot-frame point rendered through pybullet's matrices lands on the pixel the
            // pinhole model gives (y flipped: OpenGL's window y is up)
            let c = cam();
            let bh = 0.05;
            let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
            let base = Point3::new(x, y, bh);
            let g = ball_at(d, b);
            let world = Point3::from(base.coords + rot * (g.coords - Vector3::new(0.0, 0.0, bh)));
            let clip = c.projection_matrix(false)
                * c.view_matrix(&base, rot.matrix(), bh)
                * world.to_homogeneous();
            let ndc = clip.xyz() / clip.w;
            let px = Point2::new((ndc.x + 1.0) * 128.0, (1.0 - ndc.y) * 110.0);
            let want = c.project_point(&g);
            prop_assert!((px - want).norm() < 1e-9, "{} vs {}", px, want);
            // and the robot-frame round trip through the world poses is the identity
            let back = ball_in_robot_frame(&base, rot.matrix(), &world, bh);
            prop_assert!((back - g).norm() < 1e-12);
        }
    }
}
