//! The goal's image: the goal's back panel, a planar rectangle, images to a quadrilateral. It is
//! clipped to the camera's depth range and to the image (Sutherland-Hodgman), and segmentation
//! of a rendered frame sees the clipped polygon: its area centroid, area and width.

use nalgebra::{Matrix3, Point2, Point3};

use super::matrices::ball_in_robot_frame;
use super::Camera;

/// What colour segmentation reports about a planar polygon (the goal's panel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelImage {
    /// The area centroid (x, y) in pixels; meaningless when not visible.
    pub centroid: Point2<f64>,
    /// The polygon's area in pixels.
    pub area: f64,
    /// Its apparent width: the extent of the clipped polygon along the image's x axis, px.
    pub width: f64,
    /// Whether any of it is in the image.
    pub visible: bool,
    /// Whether all of it is: nothing was clipped.
    pub fully_in_view: bool,
}

impl PanelImage {
    /// Nothing of the polygon in the image.
    pub const INVISIBLE: PanelImage = PanelImage {
        centroid: Point2::new(0.0, 0.0),
        area: 0.0,
        width: 0.0,
        visible: false,
        fully_in_view: false,
    };
}

/// The part of `polygon` where `inside(p) >= 0`, for an `inside` linear along edges
/// (Sutherland-Hodgman against one half-space): each crossing edge contributes the point where
/// `inside` is 0.
fn clip<P: Copy>(
    polygon: &[P],
    inside: impl Fn(&P) -> f64,
    lerp: impl Fn(&P, &P, f64) -> P,
) -> Vec<P> {
    let mut out = Vec::with_capacity(polygon.len() + 2);
    for (i, cur) in polygon.iter().enumerate() {
        let prev = &polygon[(i + polygon.len() - 1) % polygon.len()];
        let (dc, dp) = (inside(cur), inside(prev));
        if (dc >= 0.0) != (dp >= 0.0) {
            out.push(lerp(prev, cur, dp / (dp - dc)));
        }
        if dc >= 0.0 {
            out.push(*cur);
        }
    }
    out
}

/// Area (positive) and area centroid of a simple polygon (the shoelace formula).
fn area_centroid(polygon: &[Point2<f64>]) -> (f64, Point2<f64>) {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    // about the first vertex: no cancellation of large coordinates
    let o = polygon[0];
    for i in 1..polygon.len().saturating_sub(1) {
        let (p, q) = (polygon[i] - o, polygon[i + 1] - o);
        let cross = p.x * q.y - q.x * p.y;
        a += cross;
        cx += (p.x + q.x) * cross;
        cy += (p.y + q.y) * cross;
    }
    if a == 0.0 {
        return (0.0, o);
    }
    (
        a.abs() / 2.0,
        Point2::new(o.x + cx / (3.0 * a), o.y + cy / (3.0 * a)),
    )
}

impl Camera {
    /// The image of the planar polygon with vertices `corners_robot` (robot frame, in order
    /// around it): clipped to the depth range [near, far] in the camera frame, projected,
    /// clipped to the image rectangle, then its area centroid, area and x extent. A polygon
    /// with a NaN vertex, or nothing left after clipping, is not visible.
    pub fn project_polygon(&self, corners_robot: &[Point3<f64>]) -> PanelImage {
        if corners_robot.len() < 3
            || corners_robot
                .iter()
                .any(|p| !p.coords.iter().all(|c| c.is_finite()))
        {
            return PanelImage::INVISIBLE;
        }
        let cam: Vec<Point3<f64>> = corners_robot.iter().map(|p| self.to_camera(p)).collect();
        let lerp3 = |a: &Point3<f64>, b: &Point3<f64>, t: f64| a + (b - a) * t;
        let (near, far) = (self.params.near, self.params.far);
        let cam = clip(&cam, |p| p.z - near, lerp3);
        let cam = clip(&cam, |p| far - p.z, lerp3);
        if cam.len() < 3 {
            return PanelImage::INVISIBLE;
        }
        let mut poly: Vec<Point2<f64>> = cam
            .iter()
            .map(|c| self.pixel(&Point2::new(c.x / c.z, c.y / c.z)))
            .collect();
        let (w, h) = (self.width as f64, self.height as f64);
        let inside_image = poly
            .iter()
            .all(|p| p.x >= 0.0 && p.x <= w && p.y >= 0.0 && p.y <= h);
        let lerp2 = |a: &Point2<f64>, b: &Point2<f64>, t: f64| a + (b - a) * t;
        poly = clip(&poly, |p| p.x, lerp2);
        poly = clip(&poly, |p| w - p.x, lerp2);
        poly = clip(&poly, |p| p.y, lerp2);
        poly = clip(&poly, |p| h - p.y, lerp2);
        if poly.len() < 3 {
            return PanelImage::INVISIBLE;
        }
        let (area, centroid) = area_centroid(&poly);
        if area <= 0.0 {
            return PanelImage::INVISIBLE;
        }
        let (lo, hi) = poly
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.x), hi.max(p.x))
            });
        PanelImage {
            centroid,
            area,
            width: hi - lo,
            visible: true,
            fully_in_view: inside_image && cam.len() == corners_robot.len(),
        }
    }

    /// [`Camera::project_polygon`] of a polygon given in the world, seen from the robot's
    /// base pose as pybullet reports it (position, row-major rotation) and `base_height`, the
    /// height of the base link's origin above the robot frame's.
    pub fn project_panel(
        &self,
        base_position: &Point3<f64>,
        base_rotation: &Matrix3<f64>,
        base_height: f64,
        corners_world: &[Point3<f64>],
    ) -> PanelImage {
        let robot: Vec<Point3<f64>> = corners_world
            .iter()
            .map(|p| ball_in_robot_frame(base_position, base_rotation, p, base_height))
            .collect();
        self.project_polygon(&robot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{cam, close};
    use proptest::prelude::*;

    /// A vertical rectangle facing the robot, `distance` m ahead, `half_width` m to either
    /// side of `y`, from the floor to `height`.
    fn panel(distance: f64, y: f64, half_width: f64, height: f64) -> [Point3<f64>; 4] {
        [
            Point3::new(distance, y - half_width, 0.0),
            Point3::new(distance, y - half_width, height),
            Point3::new(distance, y + half_width, height),
            Point3::new(distance, y + half_width, 0.0),
        ]
    }

    /// Sub-pixel samples per pixel side of `sample`: pixel centres alone put a horizontal
    /// edge up to half a pixel from where it is, which moves the counted centroid by as much.
    const SUB: usize = 4;

    /// The sample points (SUB x SUB per pixel) inside the projected quadrilateral (the image of
    /// a planar convex polygon is convex while it lies in front of the camera): their count in
    /// pixels, their centroid and the x extent of the samples' cells.
    fn sample(c: &Camera, corners: &[Point3<f64>]) -> (f64, Point2<f64>, f64) {
        let q: Vec<Point2<f64>> = corners.iter().map(|p| c.project_point(p)).collect();
        let sign = {
            let (a, b, d) = (q[0], q[1], q[2]);
            ((b - a).perp(&(d - b))).signum()
        };
        let step = 1.0 / SUB as f64;
        let (mut n, mut su, mut sv, mut lo, mut hi) =
            (0.0, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        // only the samples of the quadrilateral's bounding box (within the image) can be inside
        let range = |lo: f64, hi: f64, size: usize| {
            let clamp = |v: f64| (v * SUB as f64).clamp(0.0, (size * SUB) as f64) as usize;
            clamp(lo.floor())..clamp(hi.ceil())
        };
        let (xs, ys) = (q.iter().map(|p| p.x), q.iter().map(|p| p.y));
        let rows = range(
            ys.clone().fold(f64::INFINITY, f64::min),
            ys.fold(f64::NEG_INFINITY, f64::max),
            c.height(),
        );
        let cols = range(
            xs.clone().fold(f64::INFINITY, f64::min),
            xs.fold(f64::NEG_INFINITY, f64::max),
            c.width(),
        );
        for i in rows {
            for j in cols.clone() {
                let p = Point2::new((j as f64 + 0.5) * step, (i as f64 + 0.5) * step);
                let inside = (0..q.len()).all(|k| {
                    let (a, b) = (q[k], q[(k + 1) % q.len()]);
                    sign * (b - a).perp(&(p - a)) >= 0.0
                });
                if inside {
                    n += 1.0;
                    su += p.x;
                    sv += p.y;
                    lo = lo.min(j as f64 * step);
                    hi = hi.max((j + 1) as f64 * step);
                }
            }
        }
        (n * step * step, Point2::new(su / n, sv / n), hi - lo)
    }

    #[test]
    fn a_square_in_the_image_is_its_own_polygon() {
        let c = cam();
        // a panel straight ahead images symmetric about the principal point's column
        let img = c.project_polygon(&panel(2.0, 0.0, 0.5, 0.5));
        assert!(img.visible && img.fully_in_view);
        assert!(close(img.centroid.x, c.cx(), 1e-9));
        // its width is the extent of its corners' projections (the top ones: nearer the
        // tilted camera's focal plane, so wider apart)
        let xs: Vec<f64> = panel(2.0, 0.0, 0.5, 0.5)
            .iter()
            .map(|p| c.project_point(p).x)
            .collect();
        let extent = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - xs.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(close(img.width, extent, 1e-9) && close(xs[1] - xs[2], extent, 1e-9));
        // the polygon's area against pixel counting
        let (n, centroid, width) = sample(&c, &panel(2.0, 0.0, 0.5, 0.5));
        assert!((img.area - n).abs() <= 0.02 * n);
        assert!((img.centroid - centroid).norm() < 0.3 && (img.width - width).abs() <= 1.0);
    }

    #[test]
    fn clipped_to_the_image_and_to_the_camera() {
        let c = cam();
        // half the panel beyond the left border: the visible part's centroid is inside
        let half = c.project_polygon(&panel(1.5, 1.05, 0.5, 0.5));
        assert!(half.visible && !half.fully_in_view);
        assert!(half.centroid.x > 0.0 && half.centroid.x < c.cx());
        // wholly to the left, or behind the camera: nothing
        assert!(!c.project_polygon(&panel(1.5, 5.0, 0.5, 0.5)).visible);
        assert!(!c.project_polygon(&panel(-1.0, 0.0, 0.5, 0.5)).visible);
        // a NaN corner, or too few: nothing
        let mut nan = panel(2.0, 0.0, 0.5, 0.5);
        nan[2].x = f64::NAN;
        assert!(!c.project_polygon(&nan).visible);
        assert!(!c.project_polygon(&nan[..2]).visible);
        // a panel reaching behind the camera keeps its part in front: the polygon stays finite
        let long = [
            Point3::new(-2.0, 0.3, 0.0),
            Point3::new(-2.0, 0.3, 0.4),
            Point3::new(3.0, 0.3, 0.4),
            Point3::new(3.0, 0.3, 0.0),
        ];
        let img = c.project_polygon(&long);
        assert!(!img.visible || (img.area.is_finite() && img.area <= (256.0 * 220.0)));
    }

    #[test]
    fn world_pose_matches_robot_frame() {
        // the robot 1 m along +x, turned to face -x: a panel at world x = -1 is 2 m ahead
        let c = cam();
        let rot = Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
        let world: Vec<Point3<f64>> = panel(2.0, 0.0, 0.5, 0.5)
            .iter()
            .map(|p| Point3::new(1.0 - p.x, -p.y, p.z))
            .collect();
        let a = c.project_panel(&Point3::new(1.0, 0.0, 0.05), &rot, 0.05, &world);
        let b = c.project_polygon(&panel(2.0, 0.0, 0.5, 0.5));
        assert!((a.centroid - b.centroid).norm() < 1e-9 && close(a.area, b.area, 1e-6));
    }

    #[test]
    fn edges_between_pixel_rows_do_not_move_the_counted_centroid() {
        // both horizontal edges lie just above a row of pixel centres (9.56 and 57.57): counting
        // the centres alone put the centroid 0.45 px low
        let c = cam();
        let corners = panel(
            2.2966704705249374,
            0.47139062130999254,
            0.47773193220540816,
            0.5,
        );
        let (_, centroid, _) = sample(&c, &corners);
        assert!((c.project_polygon(&corners).centroid - centroid).norm() <= 0.25);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]

        #[test]
        fn area_and_centroid_against_pixel_counting(d in 1.0f64..5.0, y in -1.5f64..1.5,
                                                    hw in 0.3f64..0.8) {
            // a panel in front of the camera, also cut by the image border
            let c = cam();
            let corners = panel(d, y, hw, 0.5);
            let img = c.project_polygon(&corners);
            let (n, centroid, width) = sample(&c, &corners);
            prop_assume!(n >= 50.0);
            prop_assert!(img.visible);
            // pixel counting of a polygon with a perimeter P errs by about P / 2 pixels
            prop_assert!((img.area - n).abs() <= 0.05 * n + 20.0);
            // the samples put each edge within half a sample spacing of where it is
            prop_assert!((img.centroid - centroid).norm() <= 0.25);
            // counting whole columns errs by less than 1 px; the extreme corners lie up to a
            // row from the nearest sampled row, where a slanted side has moved by its slope
            let q: Vec<Point2<f64>> = corners.iter().map(|p| c.project_point(p)).collect();
            let slope = |a: Point2<f64>, b: Point2<f64>| ((b.x - a.x) / (b.y - a.y)).abs();
            let bound = 1.0 + slope(q[0], q[1]) + slope(q[2], q[3]);
            prop_assert!((img.width - width).abs() <= bound);
        }
    }
}
