//! The sphere's image: the ellipse a ball images to (the section of its tangent cone by the
//! image plane), its centroid and area in closed form, and pixel sampling where the closed
//! form does not apply.

use nalgebra::{Matrix3, Point2, Point3, Vector3};

use super::Camera;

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

impl PixelBox {
    /// Whether the box lies inside a `width` x `height` image.
    pub(super) fn within(&self, width: f64, height: f64) -> bool {
        self.u_min >= 0.0 && self.u_max <= width && self.v_min >= 0.0 && self.v_max <= height
    }
}

/// What a ball images to, before any pixel is counted.
pub(super) enum Silhouette {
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
pub(super) struct Tally {
    n: u64,
    sum_u: f64,
    sum_v: f64,
}

impl Tally {
    pub(super) fn add(&mut self, u: f64, v: f64) {
        self.n += 1;
        self.sum_u += u;
        self.sum_v += v;
    }

    /// The region's centroid and area; the sums of half-integers are exact below 2^52, so the
    /// order of summation does not matter.
    pub(super) fn image(&self, fully_in_view: bool) -> BallImage {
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

impl Camera {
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
    pub(super) fn silhouette(&self, c: &Point3<f64>) -> Silhouette {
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
        // The ray of pixel (j, i) is d = (x_j, y_i, 1). Its terms that depend on one index only
        // are computed once per column and row, each as the per-pixel expression computed it
        // (nalgebra's d.c is (x c_x + y c_y) + c_z, |d|^2 is (x^2 + y^2) + 1): the same
        // numbers, so the same pixels, at a fraction of the cost.
        let columns: Vec<(f64, f64, f64)> = (j0..j1)
            .map(|j| {
                let u = j as f64 + 0.5;
                let x = (u - self.cx()) / self.fx();
                (u, x * c.x, x * x)
            })
            .collect();
        for i in i0..i1 {
            let v = i as f64 + 0.5;
            let y = (v - self.cy()) / self.fy();
            let (ycy, yy) = (y * c.y, y * y);
            for &(u, xcx, xx) in &columns {
                let dot = (xcx + ycy) + c.z;
                // inside the tangent cone, on the camera's side (or the camera inside the ball)
                if k <= 0.0 || (dot > 0.0 && dot * dot >= ((xx + yy) + 1.0) * k) {
                    tally.add(u, v);
                }
            }
        }
        tally.image(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{ball_at, cam, close, fine};
    use crate::vision::CameraParams;
    use proptest::prelude::*;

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

    /// `rasterise` as the plain per-pixel test: each pixel's ray built and tested whole.
    fn rasterise_per_pixel(c: &Camera, ball_camera: &Point3<f64>) -> BallImage {
        let p = ball_camera.coords;
        let k = p.norm_squared() - c.params.ball_radius * c.params.ball_radius;
        let mut tally = Tally::default();
        for i in 0..c.height {
            let v = i as f64 + 0.5;
            for j in 0..c.width {
                let u = j as f64 + 0.5;
                let ray = Vector3::new((u - c.cx()) / c.fx(), (v - c.cy()) / c.fy(), 1.0);
                let dot = ray.dot(&p);
                if k <= 0.0 || (dot > 0.0 && dot * dot >= ray.norm_squared() * k) {
                    tally.add(u, v);
                }
            }
        }
        tally.image(false)
    }

    proptest! {
        // pixel loops run unoptimised under `cargo test`: fewer, still random, cases
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn rasterise_counts_the_pixels_of_the_per_pixel_test(x in -0.6f64..0.6, y in -0.5f64..0.5,
                                                             z in -0.2f64..3.0) {
            // the ball anywhere near the camera: cut by the border, behind the camera, around it
            let c = cam();
            let p = Point3::new(x, y, z);
            let (fast, plain) = (c.rasterise(&p, None), rasterise_per_pixel(&c, &p));
            prop_assert_eq!(fast.area.to_bits(), plain.area.to_bits());
            prop_assert_eq!(fast.centroid.x.to_bits(), plain.centroid.x.to_bits());
            prop_assert_eq!(fast.centroid.y.to_bits(), plain.centroid.y.to_bits());
            prop_assert_eq!(fast.visible, plain.visible);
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
    }
}
