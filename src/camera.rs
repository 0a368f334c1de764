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
//! Several formulas below keep the exact operation order of the Python implementation they
//! replace (`python/cvq/camera.py` before the move to Rust), so that seeded episodes of the
//! env give the same observations bit for bit; the comments say where.

use nalgebra::{
    IsometryMatrix3, Matrix3, Matrix4, Point2, Point3, Rotation2, Rotation3, Translation3, Vector2,
    Vector3,
};
use ndarray::{ArrayView3, Axis};

use crate::error::{CoreError, Result};
use crate::input::{ArrayRef, Layout};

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

/// What colour segmentation reports about the ball.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallImage {
    /// (x, y) in pixels; meaningless when not visible.
    pub centroid: Point2<f64>,
    /// Number of ball pixels (a continuous area for the closed form).
    pub area: f64,
    /// Whether any pixel is ball.
    pub visible: bool,
    /// Whether the whole ball image lies inside the frame.
    pub fully_in_view: bool,
}

impl BallImage {
    /// No ball pixel at all.
    pub const INVISIBLE: BallImage = BallImage {
        centroid: Point2::new(0.0, 0.0),
        area: 0.0,
        visible: false,
        fully_in_view: false,
    };
}

/// A rectangle of the image, in continuous pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelBox {
    pub u_min: f64,
    pub u_max: f64,
    pub v_min: f64,
    pub v_max: f64,
}

/// `margin` (pixels added around a ball's image) in [0, 1e6).
fn check_margin(margin: f64) -> Result<()> {
    if !(0.0..1e6).contains(&margin) {
        return Err(CoreError::new(
            "margin",
            format!("must be a number of pixels in [0, 1e6), got {}", margin),
        ));
    }
    Ok(())
}

impl PixelBox {
    /// Whether the box lies inside a `width` x `height` image.
    fn within(&self, width: f64, height: f64) -> bool {
        self.u_min >= 0.0 && self.u_max <= width && self.v_min >= 0.0 && self.v_max <= height
    }
}

/// A window of whole pixels of the image: columns `x0 .. x0 + width`, rows `y0 .. y0 + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
    /// Whether the ball's whole ellipse lies inside the image (`Camera::ball_window`); a
    /// window built by hand may say false.
    pub inside: bool,
}

impl Window {
    /// A window from a user's four numbers (x0, y0, width, height), not yet checked against
    /// an image.
    pub fn from_corner(x0: i64, y0: i64, width: i64, height: i64) -> Result<Window> {
        let side = |v: i64| usize::try_from(v).ok().filter(|&v| v as i64 <= MAX_SIDE);
        match (side(x0), side(y0), side(width), side(height)) {
            (Some(x0), Some(y0), Some(width), Some(height)) => Ok(Window {
                x0,
                y0,
                width,
                height,
                inside: false,
            }),
            _ => Err(CoreError::new(
                "window",
                format!(
                    "must be four whole numbers (x0, y0, width, height) in [0, {}], got ({}, {}, \
                     {}, {})",
                    MAX_SIDE, x0, y0, width, height
                ),
            )),
        }
    }

    /// Whether the window lies inside a `frame_width` x `frame_height` image.
    fn fits(&self, frame_width: usize, frame_height: usize) -> bool {
        self.x0 + self.width <= frame_width && self.y0 + self.height <= frame_height
    }

    /// Ok when the window is not empty and lies inside a `frame_width` x `frame_height` image.
    pub fn check(&self, frame_width: usize, frame_height: usize) -> Result<()> {
        if self.width == 0 || self.height == 0 || !self.fits(frame_width, frame_height) {
            return Err(CoreError::new(
                "window",
                format!(
                    "must be a non-empty rectangle (x0, y0, width, height) inside the {} x {} \
                     image, got ({}, {}, {}, {})",
                    frame_width, frame_height, self.x0, self.y0, self.width, self.height
                ),
            ));
        }
        Ok(())
    }
}

/// What a ball images to, before any pixel is counted.
enum Silhouette {
    /// Nothing: behind the camera, beyond the far plane, or at a NaN position.
    Nothing,
    /// Not an ellipse (the camera inside the ball, or its tangent cone reaching behind the
    /// camera): only sampling every pixel handles it.
    NotAnEllipse,
    /// An ellipse: its centroid, its bounding box and its area, pixels.
    Ellipse {
        centre: Point2<f64>,
        bounds: PixelBox,
        area: f64,
    },
}

/// Pixel sums of a sampled ball region.
#[derive(Default)]
struct Tally {
    n: u64,
    sum_u: f64,
    sum_v: f64,
}

impl Tally {
    fn add(&mut self, u: f64, v: f64) {
        self.n += 1;
        self.sum_u += u;
        self.sum_v += v;
    }

    /// The region's centroid and area; the sums of half-integers are exact below 2^52, so the
    /// order of summation does not matter.
    fn image(&self, fully_in_view: bool) -> BallImage {
        if self.n == 0 {
            return BallImage::INVISIBLE;
        }
        let n = self.n as f64;
        BallImage {
            centroid: Point2::new(self.sum_u / n, self.sum_v / n),
            area: n,
            visible: true,
            fully_in_view,
        }
    }
}

/// The pinhole camera fixed on the robot, tilted down; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    params: CameraParams,
    width: usize,
    height: usize,
    /// K: camera-frame rays (x/z, y/z, 1) to homogeneous pixels.
    intrinsics: Matrix3<f64>,
    /// The camera's pose in the robot frame (camera frame -> robot frame).
    pose: IsometryMatrix3<f64>,
}

fn check_range(arg: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<()> {
    if v.is_finite() && v > lo && v < hi {
        Ok(())
    } else {
        Err(CoreError::new(arg, format!("{}, got {}", what, v)))
    }
}

fn check_finite(arg: &str, v: f64) -> Result<()> {
    check_range(arg, v, f64::NEG_INFINITY, f64::INFINITY, "must be finite")
}

fn check_side(arg: &str, v: i64) -> Result<usize> {
    if (1..=MAX_SIDE).contains(&v) {
        Ok(v as usize)
    } else {
        Err(CoreError::new(
            arg,
            format!("must be between 1 and {} pixels, got {}", MAX_SIDE, v),
        ))
    }
}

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
    /// A camera from its design values, or the first value out of range.
    pub fn new(p: CameraParams) -> Result<Camera> {
        let width = check_side("width", p.width)?;
        let height = check_side("height", p.height)?;
        let angle = "must be a half-angle in (0, 90) degrees";
        check_range("half_angle_x_deg", p.half_angle_x_deg, 0.0, 90.0, angle)?;
        check_range("half_angle_y_deg", p.half_angle_y_deg, 0.0, 90.0, angle)?;
        let tilt = "must be in (-90, 90) degrees";
        check_range("tilt_deg", p.tilt_deg, -90.0, 90.0, tilt)?;
        let positive = "must be positive and finite";
        check_range("ball_radius", p.ball_radius, 0.0, f64::INFINITY, positive)?;
        check_finite("goal_distance", p.goal_distance)?;
        check_finite("camera_x", p.camera_x)?;
        check_range("near", p.near, 0.0, f64::INFINITY, positive)?;
        check_range(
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
        // +-cos of the tilt exactly, as in the hand-written matrix it replaces.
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
    fn pixel(&self, normalised: &Point2<f64>) -> Point2<f64> {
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

    /// Centroid and area of the ball's image region, as segmentation would see it.
    ///
    /// `ball_robot` is the ball centre in the robot frame. Inside the frame the sphere images
    /// to an ellipse (the section of its tangent cone by the image plane), whose centroid and
    /// area are computed in closed form; this centroid is not the projection of the ball
    /// centre, the difference reaches a few pixels near the image corners. When the ellipse
    /// crosses the image border, or the ball is so close to the image plane that its image is
    /// not an ellipse, the region is sampled at pixel centres (`rasterise`). A ball beyond the
    /// far plane, behind the camera or at a NaN position is not visible.
    pub fn project_ball(&self, ball_robot: &Point3<f64>) -> BallImage {
        let c = self.to_camera(ball_robot);
        let (centre, ellipse, area) = match self.silhouette(&c) {
            Silhouette::Nothing => return BallImage::INVISIBLE,
            Silhouette::NotAnEllipse => return self.rasterise(&c, None),
            Silhouette::Ellipse {
                centre,
                bounds,
                area,
            } => (centre, bounds, area),
        };
        let (w, h) = (self.width as f64, self.height as f64);
        if ellipse.within(w, h) {
            return BallImage {
                centroid: centre,
                area,
                visible: true,
                fully_in_view: true,
            };
        }
        if ellipse.u_max <= 0.0 || ellipse.u_min >= w || ellipse.v_max <= 0.0 || ellipse.v_min >= h
        {
            return BallImage::INVISIBLE;
        }
        self.rasterise(&c, Some(ellipse))
    }

    /// What the ball (centre `c` in the camera frame) images to, before any pixel is counted.
    fn silhouette(&self, c: &Point3<f64>) -> Silhouette {
        let r = self.params.ball_radius;
        // a NaN position comes from a broken simulation
        if !c.coords.iter().all(|v| v.is_finite()) || c.z - r > self.params.far {
            return Silhouette::Nothing;
        }
        let k = c.coords.norm_squared() - r * r;
        if k <= 0.0 {
            return Silhouette::NotAnEllipse; // the camera is inside the ball
        }
        if c.z <= r * 1.001 {
            // The tangent cone reaches behind the camera: a hyperbola or parabola on the image
            // plane, or nothing. Only pixel sampling handles all of these.
            if c.z <= -r {
                return Silhouette::Nothing;
            }
            return Silhouette::NotAnEllipse;
        }
        // The tangent cone: rays d = (x, y, 1) with (d.c)^2 >= k |d|^2, i.e. d^T M d >= 0 with
        // M = c c^T - k I, a conic on the image plane (an ellipse here, since z > r).
        let m = c.coords * c.coords.transpose() - Matrix3::from_diagonal_element(k);
        // Its centre is the pole of the line at infinity, M^-1 (0, 0, 1)^T: up to scale the
        // adjugate's last column, the cross product of M's first two columns (M is symmetric).
        // Its last entry is the determinant of the 2x2 block, positive for an ellipse.
        let pole = m.column(0).cross(&m.column(1));
        let det2 = pole.z;
        let centre = Vector3::new(pole.x / det2, pole.y / det2, 1.0);
        // The conic's value at the centre: the ellipse is d^T S d <= s, S = -(2x2 block of M).
        let s = m.column(2).dot(&centre);
        // half the width and height of the ellipse's bounding box, pixels
        let hw = (s * -m[(1, 1)] / det2).max(0.0).sqrt() * self.fx();
        let hh = (s * -m[(0, 0)] / det2).max(0.0).sqrt() * self.fy();
        let uv = self.pixel(&Point2::new(centre.x, centre.y));
        Silhouette::Ellipse {
            centre: uv,
            bounds: PixelBox {
                u_min: uv.x - hw,
                u_max: uv.x + hw,
                v_min: uv.y - hh,
                v_max: uv.y + hh,
            },
            // area of the ellipse: pi s / sqrt(det S), scaled from normalised to pixels
            area: std::f64::consts::PI * s / det2.sqrt() * self.fx() * self.fy(),
        }
    }

    /// The window of the image sure to hold every pixel of the ball (centre `ball_robot` in
    /// the robot frame), for rendering only that window: the bounding box of the ball's
    /// elliptical image widened by `margin` pixels on every side, rounded out to whole pixels
    /// and clipped to the image. None when the ball is not seen, or its image is not an
    /// ellipse (the camera inside the ball, or the ball reaching behind the camera's plane):
    /// then only the whole frame will do. `inside` tells whether the ellipse lies entirely
    /// within the image.
    pub fn ball_window(&self, ball_robot: &Point3<f64>, margin: f64) -> Result<Option<Window>> {
        check_margin(margin)?;
        let c = self.to_camera(ball_robot);
        let Silhouette::Ellipse { bounds: b, .. } = self.silhouette(&c) else {
            return Ok(None);
        };
        Ok(self.window_of(&b, margin))
    }

    /// The window of the pixel box `b` widened by `margin`, in whole pixels clipped to the
    /// image; None when nothing of it is inside.
    fn window_of(&self, b: &PixelBox, margin: f64) -> Option<Window> {
        // [lo, hi) in whole pixels, clipped to [0, side)
        let span = |lo: f64, hi: f64, side: usize| -> Option<(usize, usize)> {
            let a = (lo - margin).floor().max(0.0);
            let z = (hi + margin).ceil().min(side as f64);
            (a < z).then_some((a as usize, z as usize))
        };
        let (Some((x0, x1)), Some((y0, y1))) = (
            span(b.u_min, b.u_max, self.width),
            span(b.v_min, b.v_max, self.height),
        ) else {
            return None;
        };
        Some(Window {
            x0,
            y0,
            width: x1 - x0,
            height: y1 - y0,
            inside: b.within(self.width as f64, self.height as f64),
        })
    }

    /// Whether a frame rendered with a mesh inscribed in the ball's sphere (pybullet's, whose
    /// vertices lie on the sphere) is sure to hold no pixel of the ball (centre `ball_robot`
    /// in the robot frame): the ball wholly behind the camera's plane, or its elliptical image
    /// widened by `margin` pixels wholly outside the image (the mesh images inside the
    /// ellipse). False whenever only a rendered frame can tell: an image that is not an
    /// ellipse (the camera inside the ball, the ball reaching behind the camera's plane), a
    /// ball beyond the far plane (the renderer clips each fragment, in float32, and a sphere
    /// centred beyond it may still reach it), or a NaN position.
    pub fn ball_out_of_sight(&self, ball_robot: &Point3<f64>, margin: f64) -> Result<bool> {
        check_margin(margin)?;
        let c = self.to_camera(ball_robot);
        if c.z <= -self.params.ball_radius {
            return Ok(true); // wholly behind the camera's plane (false for NaN)
        }
        Ok(match self.silhouette(&c) {
            Silhouette::Ellipse { bounds: b, .. } => self.window_of(&b, margin).is_none(),
            _ => false,
        })
    }

    /// The ball region sampled at pixel centres: the pixels whose central ray meets the ball
    /// (centre `ball_camera` in the camera frame), counted as the segmentation of a rendered
    /// frame counts them. Only the pixels inside `bounds` are visited (the whole image when
    /// None). The result is never `fully_in_view`: this is the path for balls cut by the
    /// border.
    pub fn rasterise(&self, ball_camera: &Point3<f64>, bounds: Option<PixelBox>) -> BallImage {
        let (j0, j1, i0, i1) = match bounds {
            None => (0, self.width, 0, self.height),
            Some(b) => {
                let clamp = |x: f64, hi: usize| (x.max(0.0) as usize).min(hi);
                (
                    clamp(b.u_min.floor(), self.width),
                    clamp(b.u_max.ceil() + 1.0, self.width),
                    clamp(b.v_min.floor(), self.height),
                    clamp(b.v_max.ceil() + 1.0, self.height),
                )
            }
        };
        let c = ball_camera.coords;
        let r = self.params.ball_radius;
        let k = c.norm_squared() - r * r;
        let mut tally = Tally::default();
        for i in i0..i1 {
            let v = i as f64 + 0.5;
            let y = (v - self.cy()) / self.fy();
            for j in j0..j1 {
                let u = j as f64 + 0.5;
                let ray = Vector3::new((u - self.cx()) / self.fx(), y, 1.0);
                let dot = ray.dot(&c);
                // inside the tangent cone, on the camera's side (or the camera inside the ball)
                if k <= 0.0 || (dot > 0.0 && dot * dot >= ray.norm_squared() * k) {
                    tally.add(u, v);
                }
            }
        }
        tally.image(false)
    }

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
    // R^T (ball - base), then up by the base height: the order of the Python code it replaces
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

/// Whether a pixel is the orange ball: red dominates strongly and green sits between (orange,
/// not red or yellow): R >= 40, G <= 0.8 R, B <= 0.35 R and G >= 0.2 R, in integers. These
/// ratios survive the renderer's diffuse shading, which scales all three channels alike, and
/// reject the grey floor, the blue robot, the black wheels and the white sky.
fn is_ball(r: u8, g: u8, b: u8) -> bool {
    let (r, g, b) = (r as u32, g as u32, b as u32);
    r >= 40 && 5 * g <= 4 * r && 20 * b <= 7 * r && 5 * g >= r
}

/// Finds the orange ball in an (H, W, 3) RGB or (H, W, 4) RGBA image by its colour (any memory
/// layout). The centroid is the mean pixel centre, (mean column + 0.5, mean row + 0.5);
/// `fully_in_view` is true when no ball pixel touches the image border.
pub fn segment_ball(image: ArrayView3<u8>) -> Result<BallImage> {
    let (h, w, _) = image.dim();
    let whole = Window {
        x0: 0,
        y0: 0,
        width: w,
        height: h,
        inside: false,
    };
    Ok(segment_window(image, &whole, w, h)?.0)
}

/// The segmentation of a `frame_width` x `frame_height` frame of which `image` is the
/// `window`: the same centroid, area and visibility as [`segment_ball`] of the whole frame
/// when every ball pixel of the frame lies in the window, and whether a ball pixel touches an
/// edge of the window inside the frame (then the ball may reach beyond the window, and only
/// the whole frame can tell). Each ball pixel adds its frame coordinates, in the frame's
/// row-major order, so the sums are those of the whole frame (and sums of half-integers are
/// exact anyway); `fully_in_view` looks at the frame's border.
pub fn segment_window(
    image: ArrayView3<u8>,
    window: &Window,
    frame_width: usize,
    frame_height: usize,
) -> Result<(BallImage, bool)> {
    let (h, w, channels) = image.dim();
    if channels != 3 && channels != 4 {
        return Err(CoreError::new(
            "rgb",
            format!(
                "expected 3 (RGB) or 4 (RGBA) channels, got an image of shape ({}, {}, {})",
                h, w, channels
            ),
        ));
    }
    if (h, w) != (window.height, window.width) {
        return Err(CoreError::new(
            "rgb",
            format!(
                "expected the window's {} x {} pixels, got an image of shape ({}, {}, {})",
                window.width, window.height, h, w, channels
            ),
        ));
    }
    if !window.fits(frame_width, frame_height) {
        window.check(frame_width, frame_height)?; // names the window and the frame
    }
    let (x0, y0) = (window.x0, window.y0);
    let mut tally = Tally::default();
    let (mut border, mut edge) = (false, false);
    for (i, row) in image.outer_iter().enumerate() {
        let fi = y0 + i;
        for (j, px) in row.lanes(Axis(1)).into_iter().enumerate() {
            if is_ball(px[0], px[1], px[2]) {
                let fj = x0 + j;
                tally.add(fj as f64 + 0.5, fi as f64 + 0.5);
                let on_border =
                    fi == 0 || fj == 0 || fi + 1 == frame_height || fj + 1 == frame_width;
                border |= on_border;
                // an edge of the window that is not the frame's border
                edge |= (i == 0 && fi > 0)
                    || (j == 0 && fj > 0)
                    || (i + 1 == h && fi + 1 < frame_height)
                    || (j + 1 == w && fj + 1 < frame_width);
            }
        }
    }
    Ok((tally.image(!border), edge))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{s, Array3};
    use proptest::prelude::*;

    fn cam() -> Camera {
        Camera::new(CameraParams::default()).unwrap()
    }

    /// The paper's camera sampled `factor` times finer: same angles, more pixels.
    fn fine(factor: i64) -> Camera {
        Camera::new(CameraParams {
            width: 256 * factor,
            height: 220 * factor,
            ..CameraParams::default()
        })
        .unwrap()
    }

    /// A floor-level ball `distance` m from the robot's centre, `bearing` degrees left.
    fn ball_at(distance: f64, bearing: f64) -> Point3<f64> {
        let g = ground_point(&Point2::origin(), 0.0, distance, bearing);
        Point3::new(g.x, g.y, 0.11)
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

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
    fn goal_ball_half_a_metre_ahead_is_the_image_centre() {
        // ball (0.5, 0, 0.11): d = (0.5, 0, -0.5 tan t); camera X = -dy = 0 exactly, so the
        // conic's B = D = 0 and x0 = 0: u = 128 exactly; Y = 0.5 (c tan t - s) = 0 up to
        // rounding, so v = 110 within 1e-12
        let img = cam().project_ball(&Point3::new(0.5, 0.0, 0.11));
        assert!(img.visible && img.fully_in_view);
        assert_eq!(img.centroid.x, 128.0);
        assert!(close(img.centroid.y, 110.0, 1e-12), "{:?}", img);
    }

    #[test]
    fn ball_on_the_optical_axis_is_a_centred_ellipse_of_known_area() {
        // On the axis at distance d the tangent cone has half-angle a, sin a = r / d; on the
        // plane z = 1 it cuts a circle of radius tan a, tan^2 a = r^2 / (d^2 - r^2): pixels
        // stretch it into an ellipse of area pi fx fy r^2 / (d^2 - r^2), centred at (cx, cy).
        let c = cam();
        let axis = c.pose().rotation * Vector3::z();
        for d in [0.5, 1.0, 2.0, 7.5] {
            let centre = Point3::from(c.pose().translation.vector + axis * d);
            let img = c.project_ball(&centre);
            let r2 = 0.11 * 0.11;
            let area = std::f64::consts::PI * c.fx() * c.fy() * r2 / (d * d - r2);
            assert!(img.fully_in_view);
            assert!(close(img.centroid.x, 128.0, 1e-9) && close(img.centroid.y, 110.0, 1e-9));
            assert!(
                close(img.area, area, 1e-9 * area),
                "{} vs {}",
                img.area,
                area
            );
        }
        // d = 2: tan^2 a = 0.0121 / 3.9879, area = pi * 182.80 * 190.53 * 0.003034 = 332.0 px
        let img = c.project_ball(&Point3::from(c.pose().translation.vector + axis * 2.0));
        assert!(close(img.area, 332.0, 0.1), "{}", img.area);
    }

    #[test]
    fn invisible_cases() {
        let c = cam();
        // behind the robot, far outside the field, beside the camera, beyond the far plane
        for p in [
            Point3::new(-1.0, 0.0, 0.11),
            Point3::new(1.0, 3.0, 0.11),
            Point3::new(0.0, 0.4, 0.11),
            Point3::new(25.0, 0.0, 0.11),
            Point3::new(f64::NAN, 0.0, 0.11),
            Point3::new(1.0, f64::NAN, 0.11),
        ] {
            assert!(!c.project_ball(&p).visible, "{:?}", p);
        }
        // the camera inside the ball: every pixel is ball
        let inside = c.project_ball(&Point3::from(c.pose().translation.vector));
        assert!(inside.visible && !inside.fully_in_view);
        assert_eq!(inside.area, (256 * 220) as f64);
        assert_eq!(inside.centroid, Point2::new(128.0, 110.0));
    }

    #[test]
    fn ball_cut_by_the_border_is_sampled() {
        // near the left edge of the 256-px camera, against one twice as wide with the same
        // focal length (half-angle atan(2 tan 35 deg)) that sees the whole ellipse
        let wide = Camera::new(CameraParams {
            width: 512,
            half_angle_x_deg: (2.0 * 35f64.to_radians().tan()).atan().to_degrees(),
            ..CameraParams::default()
        })
        .unwrap();
        let p = ball_at(1.0, 35.0 * 0.97);
        let (part, whole) = (cam().project_ball(&p), wide.project_ball(&p));
        assert!(part.visible && !part.fully_in_view && whole.fully_in_view);
        assert!(0.2 * whole.area < part.area && part.area < 0.8 * whole.area);
        assert!(part.centroid.x < 20.0 && whole.centroid.x - 128.0 < part.centroid.x);
    }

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

    /// A 4 x 5 image of grey with ball pixels at the given (row, column) places.
    fn tiny(ball: &[(usize, usize)], channels: usize) -> Array3<u8> {
        let mut img = Array3::from_elem((4, 5, channels), 140u8);
        for &(i, j) in ball {
            img.slice_mut(s![i, j, ..3])
                .assign(&ndarray::arr1(&[200, 90, 0]));
        }
        img
    }

    #[test]
    fn segmentation_of_a_tiny_image() {
        // three ball pixels at (row, col) (1,1), (1,2), (2,2): columns 1, 2, 2 average 5/3,
        // rows 1, 1, 2 average 4/3, plus half a pixel each, i.e. the pixel centres' sums over
        // three: (1.5 + 2.5 + 2.5) / 3 and (1.5 + 1.5 + 2.5) / 3; none on the border
        let img = tiny(&[(1, 1), (1, 2), (2, 2)], 3);
        let seg = segment_ball(img.view()).unwrap();
        assert_eq!(seg.centroid, Point2::new(6.5 / 3.0, 5.5 / 3.0));
        assert_eq!(
            (seg.area, seg.visible, seg.fully_in_view),
            (3.0, true, true)
        );
        // RGBA gives the same; a pixel on the last column touches the border
        assert_eq!(
            segment_ball(tiny(&[(1, 1), (1, 2), (2, 2)], 4).view()).unwrap(),
            seg
        );
        let edge = segment_ball(tiny(&[(1, 1), (2, 4)], 3).view()).unwrap();
        assert!(edge.visible && !edge.fully_in_view);
        assert!(!segment_ball(tiny(&[], 3).view()).unwrap().visible);
        // strided views: the RGB channels of an RGBA buffer, every other column, flipped rows
        let rgba = tiny(&[(1, 1), (1, 2), (2, 2)], 4);
        assert_eq!(segment_ball(rgba.slice(s![.., .., ..3])).unwrap(), seg);
        // columns 0, 2, 4 keep the two pixels of column 2, now column 1, rows 1 and 2
        let cols = segment_ball(rgba.slice(s![.., ..;2, ..])).unwrap();
        assert_eq!((cols.area, cols.centroid), (2.0, Point2::new(1.5, 2.0)));
        // rows reversed: rows 1, 1, 2 become 2, 2, 1
        let flipped = segment_ball(rgba.slice(s![..;-1, .., ..])).unwrap();
        assert_eq!(flipped.centroid, Point2::new(6.5 / 3.0, 6.5 / 3.0));
        // two channels is not an image
        let e = segment_ball(Array3::<u8>::zeros((2, 2, 2)).view()).unwrap_err();
        assert_eq!(e.arg, "rgb");
    }

    #[test]
    fn colour_rule_at_its_thresholds() {
        // R >= 40, 5 G <= 4 R, 20 B <= 7 R, 5 G >= R, each met with equality at (40, 32, 14)
        // and (40, 8, 0), each broken by one unit
        assert!(is_ball(40, 32, 14) && is_ball(40, 8, 0));
        assert!(!is_ball(39, 31, 13)); // too dark
        assert!(!is_ball(40, 33, 14)); // too yellow
        assert!(!is_ball(40, 32, 15)); // too blue
        assert!(!is_ball(40, 7, 0)); // too red
        assert!(!is_ball(140, 140, 140) && !is_ball(38, 64, 166) && !is_ball(255, 255, 255));
        // the extremes do not overflow
        assert!(!is_ball(255, 255, 0) && is_ball(255, 204, 89));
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

    #[test]
    fn ball_window_edge_cases() {
        let c = cam();
        // nothing to window: behind, beyond the far plane, NaN, camera inside the ball
        for p in [
            Point3::new(-1.0, 0.0, 0.11),
            Point3::new(25.0, 0.0, 0.11),
            Point3::new(f64::NAN, 0.0, 0.11),
            Point3::from(c.pose().translation.vector),
            Point3::new(1.0, 3.0, 0.11), // an ellipse wholly outside the image
        ] {
            assert_eq!(c.ball_window(&p, 2.0).unwrap(), None, "{:?}", p);
        }
        // the goal ball: centred, inside, about 77 px across plus the margin
        let w = c
            .ball_window(&Point3::new(0.5, 0.0, 0.11), 2.0)
            .unwrap()
            .unwrap();
        assert!(
            w.inside && w.x0 + w.width / 2 == 128 && (80..=86).contains(&w.width),
            "{:?}",
            w
        );
        // cut by the left edge: clipped at column 0, not inside
        let cut = c.ball_window(&ball_at(1.0, 34.0), 2.0).unwrap().unwrap();
        assert!(cut.x0 == 0 && !cut.inside, "{:?}", cut);
        for m in [-0.5, f64::NAN, 1e7] {
            assert_eq!(
                c.ball_window(&ball_at(1.0, 0.0), m).unwrap_err().arg,
                "margin"
            );
        }
    }

    #[test]
    fn ball_out_of_sight_only_where_no_pixel_can_hold_the_ball() {
        let c = cam();
        let r = c.params().ball_radius;
        // behind the camera, an ellipse wholly outside the image (beside and above it)
        for p in [
            Point3::new(-1.0, 0.0, 0.11),
            Point3::new(1.0, 3.0, 0.11),
            Point3::new(1.0, -3.0, 0.11),
            Point3::new(2.0, 0.0, 3.0),
        ] {
            assert!(c.ball_out_of_sight(&p, 2.0).unwrap(), "{:?}", p);
            assert_eq!(c.ball_window(&p, 2.0).unwrap(), None, "{:?}", p);
        }
        // seen, cut by the border, beyond the far plane, NaN, the camera inside the ball,
        // the ball reaching behind the camera's plane: not sure
        let eye = Point3::from(c.pose().translation.vector);
        for p in [
            Point3::new(0.5, 0.0, 0.11),
            ball_at(1.0, 34.0),
            Point3::new(25.0, 0.0, 0.11),
            Point3::new(f64::NAN, 0.0, 0.11),
            eye,
            Point3::new(0.0, 0.5, eye.z),
        ] {
            assert!(!c.ball_out_of_sight(&p, 2.0).unwrap(), "{:?}", p);
        }
        // the margin counts: an ellipse just off the left border is out of sight with no
        // margin, in sight with a wide one
        let mut y = 0.5;
        while c
            .ball_window(&Point3::new(1.0, y, r), 0.0)
            .unwrap()
            .is_some()
        {
            y += 1e-3;
        }
        let p = Point3::new(1.0, y, r);
        assert!(c.ball_out_of_sight(&p, 0.0).unwrap());
        assert!(!c.ball_out_of_sight(&p, 10.0).unwrap());
        assert_eq!(c.ball_out_of_sight(&p, -1.0).unwrap_err().arg, "margin");
    }

    #[test]
    fn segment_window_checks_its_arguments() {
        let img = tiny(&[(1, 1)], 3);
        let w = Window::from_corner(2, 3, 5, 4).unwrap();
        assert!(segment_window(img.view(), &w, 7, 7).is_ok());
        assert_eq!(
            segment_window(img.view(), &w, 6, 7).unwrap_err().arg,
            "window"
        );
        let other = Window::from_corner(0, 0, 4, 4).unwrap();
        assert_eq!(
            segment_window(img.view(), &other, 7, 7).unwrap_err().arg,
            "rgb"
        );
        // an empty image of an empty window: nothing seen
        let empty = Array3::<u8>::zeros((0, 0, 3));
        assert!(!segment_ball(empty.view()).unwrap().visible);
    }

    proptest! {
        // pixel loops run unoptimised under `cargo test`: fewer, still random, cases
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn points_on_the_optical_axis_project_to_the_principal_point(d in 0.05f64..50.0) {
            let c = cam();
            let p = Point3::from(c.pose().translation.vector + c.pose().rotation * Vector3::z() * d);
            let px = c.project_point(&p);
            prop_assert!(close(px.x, 128.0, 1e-9) && close(px.y, 110.0, 1e-9));
        }

        #[test]
        fn closed_form_matches_pixel_sampling(d in 0.4f64..6.0, b in -40f64..40.0) {
            // Lattice counting converges on the ellipse as the pixels shrink. At the camera's
            // own pixels: centroids within 0.3 px (0.15 px above 1000 px of area), areas within
            // sqrt(area). Sampled 8x finer: centroids within 0.02 px (largest of 2000 random
            // cases: 0.011 px) and the fine pixel count within the square root of itself
            // (largest: 0.19 of it).
            let c = cam();
            let p = ball_at(d, b);
            let img = c.project_ball(&p);
            prop_assume!(img.fully_in_view);
            // sample only around the ellipse: three radii of a circle of its area each way
            let reach = 3.0 * (img.area / std::f64::consts::PI).sqrt();
            let around = |scale: f64| PixelBox {
                u_min: scale * (img.centroid.x - reach),
                u_max: scale * (img.centroid.x + reach),
                v_min: scale * (img.centroid.y - reach),
                v_max: scale * (img.centroid.y + reach),
            };
            let coarse = c.rasterise(&c.to_camera(&p), Some(around(1.0)));
            let tol = if img.area > 1000.0 { 0.15 } else { 0.3 };
            prop_assert!((coarse.centroid - img.centroid).norm() < tol);
            prop_assert!((coarse.area - img.area).abs() < img.area.sqrt());
            let f = fine(8);
            let ras = f.rasterise(&f.to_camera(&p), Some(around(8.0)));
            prop_assert!((ras.centroid.coords / 8.0 - img.centroid.coords).norm() < 0.02);
            let fine_area = 64.0 * img.area;
            prop_assert!((ras.area - fine_area).abs() < fine_area.sqrt());
        }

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

        #[test]
        fn ball_window_holds_every_sampled_pixel(d in 0.3f64..20.0, b in -60f64..60.0,
                                                 z in 0.0f64..0.3) {
            // every pixel whose central ray meets the ball lies inside the window, with at
            // least `margin - 1` px of clear pixels to the window's edges inside the image
            let c = cam();
            let p = Point3::new(d * b.to_radians().cos(), d * b.to_radians().sin(), 0.11 + z);
            let win = c.ball_window(&p, 2.0).unwrap();
            let ras = c.rasterise(&c.to_camera(&p), None);
            prop_assume!(ras.visible);
            let win = win.expect("a visible ball has a window");
            let (x1, y1) = (win.x0 + win.width, win.y0 + win.height);
            let cc = c.to_camera(&p).coords;
            let k = cc.norm_squared() - 0.11 * 0.11;
            for i in 0..220usize {
                for j in 0..256usize {
                    let ray = Vector3::new((j as f64 + 0.5 - c.cx()) / c.fx(),
                                           (i as f64 + 0.5 - c.cy()) / c.fy(), 1.0);
                    let dot = ray.dot(&cc);
                    if dot > 0.0 && dot * dot >= ray.norm_squared() * k {
                        prop_assert!(j > win.x0 || win.x0 == 0, "{:?} {}", win, j);
                        prop_assert!(i > win.y0 || win.y0 == 0, "{:?} {}", win, i);
                        prop_assert!(j + 1 < x1 || x1 == 256, "{:?} {}", win, j);
                        prop_assert!(i + 1 < y1 || y1 == 220, "{:?} {}", win, i);
                    }
                }
            }
            prop_assert_eq!(win.inside, c.project_ball(&p).fully_in_view);
        }

        #[test]
        fn segment_window_is_the_whole_frame(u in -20f64..100.0, v in -20f64..80.0,
                                             r in 1f64..25.0, pad in 1usize..4) {
            // a disk anywhere in an 80 x 60 frame, also cut by its border; a window around
            // it with `pad` clear pixels gives the frame's segmentation, without the edge flag
            let mut img = Array3::from_elem((60, 80, 3), 140u8);
            for i in 0..60 {
                for j in 0..80 {
                    let (pu, pv) = (j as f64 + 0.5, i as f64 + 0.5);
                    if (pu - u).powi(2) + (pv - v).powi(2) <= r * r {
                        img.slice_mut(s![i, j, ..]).assign(&ndarray::arr1(&[200, 90, 0]));
                    }
                }
            }
            let full = segment_ball(img.view()).unwrap();
            prop_assume!(full.visible);
            let clip = |x: f64, hi: usize| (x.max(0.0) as usize).min(hi);
            let (x0, x1) = (clip(u - r - pad as f64, 80), clip((u + r).ceil() + pad as f64, 80));
            let (y0, y1) = (clip(v - r - pad as f64, 60), clip((v + r).ceil() + pad as f64, 60));
            let win = Window { x0, y0, width: x1 - x0, height: y1 - y0, inside: false };
            let crop = img.slice(s![y0..y1, x0..x1, ..]);
            let (ball, edge) = segment_window(crop, &win, 80, 60).unwrap();
            prop_assert_eq!(ball, full);
            prop_assert!(!edge);
            // a window ending on the ball's last column, inside the frame, is flagged
            let last = (0..80).rev().find(|&j| (0..60).any(|i| is_ball(img[(i, j, 0)],
                img[(i, j, 1)], img[(i, j, 2)]))).unwrap();
            if last + 1 < 80 && last >= x0 {
                let tight = Window { width: last + 1 - x0, ..win };
                let crop = img.slice(s![y0..y1, x0..last + 1, ..]);
                let (ball, edge) = segment_window(crop, &tight, 80, 60).unwrap();
                prop_assert!(edge && ball == full);
            }
        }

        #[test]
        fn segmentation_of_a_disk(u in 20f64..60.0, v in 20f64..40.0, r in 2f64..18.0) {
            // a disk painted at pixel centres is found with its own centroid and pixel count
            let mut img = Array3::from_elem((60, 80, 3), 140u8);
            let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
            for i in 0..60 {
                for j in 0..80 {
                    let (pu, pv) = (j as f64 + 0.5, i as f64 + 0.5);
                    if (pu - u).powi(2) + (pv - v).powi(2) <= r * r {
                        img.slice_mut(s![i, j, ..]).assign(&ndarray::arr1(&[200, 90, 0]));
                        n += 1.0;
                        su += pu;
                        sv += pv;
                    }
                }
            }
            prop_assume!(n > 0.0);
            let seg = segment_ball(img.view()).unwrap();
            prop_assert_eq!(seg.area, n);
            prop_assert!(close(seg.centroid.x, su / n, 1e-9) && close(seg.centroid.y, sv / n, 1e-9));
        }
    }
}
