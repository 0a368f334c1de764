//! The camera's optics: its design values, the intrinsics they give (focal lengths from the
//! paper's visual angles, the principal point at the image centre) and its pose on the robot,
//! with the projection of robot-frame points to pixels.

use nalgebra::{IsometryMatrix3, Matrix3, Point2, Point3, Rotation3, Translation3, Vector3};

use crate::error::Result;
use crate::input::{check_between, check_finite_number, check_side, ArrayRef, Layout};

/// The largest image side accepted, in pixels: a full-frame pixel sampling stays cheap.
pub const MAX_SIDE: i64 = 1 << 14;

/// The design values of the camera; everything else is derived from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraParams {
    /// Image width, pixels.
    pub width: i64,
    /// Image height, pixels.
    pub height: i64,
    /// Half the horizontal field of view, degrees.
    pub half_angle_x_deg: f64,
    /// Half the vertical field of view, degrees.
    pub half_angle_y_deg: f64,
    /// Downward tilt of the optical axis below the horizon, degrees.
    pub tilt_deg: f64,
    /// Radius of the ball, metres.
    pub ball_radius: f64,
    /// Distance (from the optical centre, along the floor) at which a ball images at the
    /// principal point: the goal.
    pub goal_distance: f64,
    /// Optical centre ahead of the robot's centre, metres.
    pub camera_x: f64,
    /// Near clipping plane of the renderer, metres.
    pub near: f64,
    /// Far clipping plane: a ball beyond it is not seen, metres.
    pub far: f64,
}

impl Default for CameraParams {
    /// The paper's camera: 256 x 220 pixels, 35 / 30 degree half-angles, tilted 23.5 degrees.
    fn default() -> Self {
        CameraParams {
            width: 256,
            height: 220,
            half_angle_x_deg: 35.0,
            half_angle_y_deg: 30.0,
            tilt_deg: 23.5,
            ball_radius: 0.11,
            goal_distance: 0.5,
            camera_x: 0.0,
            near: 0.01,
            far: 20.0,
        }
    }
}

/// The pinhole camera fixed on the robot, tilted down; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub(super) params: CameraParams,
    pub(super) width: usize,
    pub(super) height: usize,
    /// K: camera-frame rays (x/z, y/z, 1) to homogeneous pixels.
    pub(super) intrinsics: Matrix3<f64>,
    /// The camera's pose in the robot frame (camera frame -> robot frame).
    pub(super) pose: IsometryMatrix3<f64>,
}

impl Camera {
    /// A camera from its design values, or the first value out of range.
    pub fn new(p: CameraParams) -> Result<Camera> {
        let width = check_side("width", p.width, MAX_SIDE)?;
        let height = check_side("height", p.height, MAX_SIDE)?;
        let angle = "must be a half-angle in (0, 90) degrees";
        check_between("half_angle_x_deg", p.half_angle_x_deg, 0.0, 90.0, angle)?;
        check_between("half_angle_y_deg", p.half_angle_y_deg, 0.0, 90.0, angle)?;
        let tilt = "must be in (-90, 90) degrees";
        check_between("tilt_deg", p.tilt_deg, -90.0, 90.0, tilt)?;
        let positive = "must be positive and finite";
        check_between("ball_radius", p.ball_radius, 0.0, f64::INFINITY, positive)?;
        check_finite_number("goal_distance", p.goal_distance)?;
        check_finite_number("camera_x", p.camera_x)?;
        check_between("near", p.near, 0.0, f64::INFINITY, positive)?;
        check_between(
            "far",
            p.far,
            p.near,
            f64::INFINITY,
            "must be finite and beyond near",
        )?;

        let fx = (width as f64 / 2.0) / p.half_angle_x_deg.to_radians().tan();
        let fy = (height as f64 / 2.0) / p.half_angle_y_deg.to_radians().tan();
        let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
        let intrinsics = Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0);
        let tilt = p.tilt_deg.to_radians();
        // the optical axis meets the centre of a ball goal_distance ahead
        let camera_height = p.ball_radius + (p.goal_distance - p.camera_x) * tilt.tan();
        // Level camera: its x (right), y (down), z (optical axis) are the robot's -y, -z, +x.
        let level = Rotation3::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        // Tilted down: turned by -tilt about its own x axis. Every entry is 0, +-1, +-sin or
        // +-cos of the tilt exactly.
        let rotation = level * Rotation3::from_axis_angle(&Vector3::x_axis(), -tilt);
        let pose = IsometryMatrix3::from_parts(
            Translation3::new(p.camera_x, 0.0, camera_height),
            rotation,
        );
        Ok(Camera {
            params: p,
            width,
            height,
            intrinsics,
            pose,
        })
    }

    pub fn params(&self) -> &CameraParams {
        &self.params
    }
    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn fx(&self) -> f64 {
        self.intrinsics[(0, 0)]
    }
    pub fn fy(&self) -> f64 {
        self.intrinsics[(1, 1)]
    }
    pub fn cx(&self) -> f64 {
        self.intrinsics[(0, 2)]
    }
    pub fn cy(&self) -> f64 {
        self.intrinsics[(1, 2)]
    }
    /// Height of the optical centre above the floor, metres.
    pub fn camera_height(&self) -> f64 {
        self.pose.translation.z
    }
    /// The 3x3 intrinsic matrix K.
    pub fn intrinsics(&self) -> &Matrix3<f64> {
        &self.intrinsics
    }
    /// The camera's pose in the robot frame: camera-frame coordinates to robot-frame ones.
    /// Its translation is the optical centre, its rotation's columns the camera axes.
    pub fn pose(&self) -> &IsometryMatrix3<f64> {
        &self.pose
    }
    /// The extrinsics: robot-frame coordinates to camera-frame ones (the inverse pose).
    pub fn robot_to_camera(&self) -> IsometryMatrix3<f64> {
        self.pose.inverse()
    }

    /// A robot-frame point in the camera frame: R (p - position), in that order of operations.
    pub fn to_camera(&self, p_robot: &Point3<f64>) -> Point3<f64> {
        self.pose.inverse_transform_point(p_robot)
    }

    /// The pixel of a normalised image-plane point (x/z, y/z): K applied to (x, y, 1).
    pub(super) fn pixel(&self, normalised: &Point2<f64>) -> Point2<f64> {
        self.intrinsics.transform_point(normalised)
    }

    /// The pixel (x, y) of a robot-frame point; no visibility check (NaN or infinite when the
    /// point is in the camera's focal plane).
    pub fn project_point(&self, p_robot: &Point3<f64>) -> Point2<f64> {
        let c = self.to_camera(p_robot);
        self.pixel(&Point2::new(c.x / c.z, c.y / c.z))
    }

    /// One point, shape (3,), or a batch, shape (B, 3), of finite coordinates, each mapped
    /// with `f` to `K` values, and the layout the input had.
    fn map_points<const K: usize>(
        &self,
        p_robot: ArrayRef,
        f: impl Fn(&Point3<f64>) -> [f64; K],
    ) -> Result<(Vec<f64>, Layout)> {
        let layout = p_robot.points("p_robot", 3)?;
        let out = p_robot
            .data
            .chunks_exact(3)
            .flat_map(|p| f(&Point3::new(p[0], p[1], p[2])))
            .collect();
        Ok((out, layout))
    }

    /// `to_camera` of one point or a batch of them (a user's array).
    pub fn to_camera_of(&self, p_robot: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        self.map_points(p_robot, |p| self.to_camera(p).coords.into())
    }

    /// `project_point` of one point or a batch of them (a user's array): 2 values per point.
    pub fn project_point_of(&self, p_robot: ArrayRef) -> Result<(Vec<f64>, Layout)> {
        self.map_points(p_robot, |p| self.project_point(p).coords.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{cam, close};
    use proptest::prelude::*;

    #[test]
    fn derived_values_by_hand() {
        // fx = 128 / tan 35 deg = 182.80..., fy = 110 / tan 30 deg = 110 sqrt 3 = 190.52...,
        // height = 0.11 + 0.5 tan 23.5 deg = 0.32741...
        let c = cam();
        assert!(close(c.fx(), 128.0 / 0.7002075382097097, 1e-9));
        assert!(close(c.fy(), 110.0 * 3f64.sqrt(), 1e-9));
        assert_eq!((c.cx(), c.cy()), (128.0, 110.0));
        assert!(close(
            c.camera_height(),
            0.11 + 0.5 * 0.4348123749609336,
            1e-12
        ));
    }

    #[test]
    fn extrinsics_are_the_tilted_camera_axes() {
        // rows of the robot->camera rotation: x right = (0,-1,0), y down = (-s,0,-c),
        // optical axis z = (c,0,-s), with s, c the sine and cosine of 23.5 deg, exactly
        let c = cam();
        let (s, co) = 23.5f64.to_radians().sin_cos();
        let want = Matrix3::new(0.0, -1.0, 0.0, -s, 0.0, -co, co, 0.0, -s);
        assert_eq!(*c.robot_to_camera().rotation.matrix(), want);
        assert_eq!(
            c.pose().translation.vector,
            Vector3::new(0.0, 0.0, c.camera_height())
        );
        // the optical centre maps to the camera origin
        let o = c.to_camera(&Point3::from(c.pose().translation.vector));
        assert_eq!(o, Point3::origin());
    }

    #[test]
    fn rejects_bad_parameters() {
        let bad = |p: CameraParams| Camera::new(p).unwrap_err().arg;
        let d = CameraParams::default();
        assert_eq!(bad(CameraParams { width: 0, ..d }), "width");
        assert_eq!(bad(CameraParams { height: -3, ..d }), "height");
        assert_eq!(
            bad(CameraParams {
                half_angle_x_deg: 90.0,
                ..d
            }),
            "half_angle_x_deg"
        );
        assert_eq!(
            bad(CameraParams {
                half_angle_y_deg: f64::NAN,
                ..d
            }),
            "half_angle_y_deg"
        );
        assert_eq!(
            bad(CameraParams {
                tilt_deg: -95.0,
                ..d
            }),
            "tilt_deg"
        );
        assert_eq!(
            bad(CameraParams {
                ball_radius: 0.0,
                ..d
            }),
            "ball_radius"
        );
        assert_eq!(
            bad(CameraParams {
                goal_distance: f64::INFINITY,
                ..d
            }),
            "goal_distance"
        );
        assert_eq!(bad(CameraParams { near: -1.0, ..d }), "near");
        assert_eq!(bad(CameraParams { far: 0.005, ..d }), "far");
        let e = Camera::new(CameraParams { width: 0, ..d }).unwrap_err();
        assert!(e.msg.contains("got 0"), "{}", e);
    }

    #[test]
    fn batches_match_single_points() {
        let c = cam();
        let pts = [1.0, 0.2, 0.11, 3.0, -0.5, 0.0];
        let (cam_rows, layout) = c.to_camera_of(ArrayRef::new(&pts, &[2, 3])).unwrap();
        let (pix, _) = c.project_point_of(ArrayRef::new(&pts, &[2, 3])).unwrap();
        assert_eq!(layout, Layout::Batch(2));
        for (k, p) in pts.chunks_exact(3).enumerate() {
            let p = Point3::new(p[0], p[1], p[2]);
            assert_eq!(
                &cam_rows[3 * k..3 * k + 3],
                c.to_camera(&p).coords.as_slice()
            );
            assert_eq!(
                &pix[2 * k..2 * k + 2],
                c.project_point(&p).coords.as_slice()
            );
        }
        let (one, layout) = c.project_point_of(ArrayRef::new(&pts[..3], &[3])).unwrap();
        assert_eq!((one.as_slice(), layout), (&pix[..2], Layout::One));
        let e = c
            .project_point_of(ArrayRef::new(&pts[..4], &[2, 2]))
            .unwrap_err();
        assert_eq!(e.arg, "p_robot");
        let e = c
            .to_camera_of(ArrayRef::new(&[f64::NAN, 0.0, 0.0], &[3]))
            .unwrap_err();
        assert_eq!(e.arg, "p_robot");
    }

    proptest! {
        #[test]
        fn points_on_the_optical_axis_project_to_the_principal_point(d in 0.05f64..50.0) {
            let c = cam();
            let p = Point3::from(c.pose().translation.vector + c.pose().rotation * Vector3::z() * d);
            let px = c.project_point(&p);
            prop_assert!(close(px.x, 128.0, 1e-9) && close(px.y, 110.0, 1e-9));
        }
    }
}
