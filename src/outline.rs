//! The ball's outline as pybullet's TinyRenderer draws it, and how surely each pixel of a frame
//! is decided (issue 16).
//!
//! The windowed observation (`cvq.envs.rendering`) renders only the ball's window, through an
//! off-centre projection. TinyRenderer computes in float32, so a pixel whose sample point lies
//! within the rounding of a triangle's edge may fall on one side of it in the whole frame and on
//! the other in the window. This module models the mesh in float64 and finds the smallest
//! margin by which any sample point of the frame is decided; when it exceeds the renderer's
//! rounding (measured below 1.1e-4 px), the window fills the very pixels the whole frame fills.
//!
//! * The mesh: pybullet draws a URDF sphere as the convex hull of 42 points on it (the support
//!   points of `btShapeHull` for the sphere: the 12 vertices of an icosahedron standing on a
//!   vertex and the 30 midpoints of its edges pushed out to the sphere; 80 triangles). Bullet's
//!   table of those directions is rounded to six decimals; these are computed exactly, and
//!   [`ball_clearance`] allows for the difference ([`DIRECTION_ERROR`]).
//! * The sampling: TinyRenderer fills pixel (row i, column j) of a `width` x `height` frame when
//!   the screen point (j, height - 1 - i) (the pixel's corner, OpenGL's y up) lies in one of the
//!   triangles by its barycentric coordinates, and skips triangles of less than 0.005 px^2.
//! * Decided: a sample point more than the margin outside the outline (the convex hull of the
//!   projected vertices, which holds every triangle) is left empty; one more than the margin
//!   inside it and inside one triangle by more than the margin from each of that triangle's
//!   edges is filled (the colour does not matter: every ball pixel passes the segmentation by
//!   a wide margin, there is no specular light). The renderer draws the front faces only, so a
//!   point near an inner edge of them is undecided too: float32 may put it outside both
//!   triangles that share the edge.

use std::sync::OnceLock;

use nalgebra::{Matrix4, Point2, Point3, Quaternion, UnitQuaternion, Vector3, Vector4};

use crate::camera::Camera;
use crate::error::{CoreError, Result};

/// The triangles TinyRenderer skips: twice their area in square pixels at most this (its
/// degenerate-triangle test), with room for rounding.
const MIN_DOUBLE_AREA: f64 = 0.02;

/// pybullet's sphere mesh on the unit sphere: vertex directions, outward triangles and edges.
#[derive(Debug)]
pub(crate) struct SphereMesh {
    pub directions: Vec<Vector3<f64>>,
    /// Counter-clockwise seen from outside.
    pub faces: Vec<[usize; 3]>,
    pub edges: Vec<[usize; 2]>,
}

/// The mesh pybullet draws for a sphere, computed once.
pub(crate) fn sphere_mesh() -> &'static SphereMesh {
    static MESH: OnceLock<SphereMesh> = OnceLock::new();
    MESH.get_or_init(build_mesh)
}

/// The icosahedron on a vertex at each pole, its lower ring at azimuths -36 - 72 k degrees and
/// its upper ring at 72 k (the orientation of Bullet's table), then its edges' midpoints.
fn icosahedron_and_midpoints() -> Vec<Vector3<f64>> {
    let z = 1.0 / 5f64.sqrt();
    let ring = 2.0 * z;
    let at = |deg: f64, z: f64| {
        let a = deg.to_radians();
        Vector3::new(ring * a.cos(), ring * a.sin(), z)
    };
    let mut v = vec![Vector3::new(0.0, 0.0, -1.0)];
    v.extend((0..5).map(|k| at(-36.0 - 72.0 * k as f64, -z)));
    v.extend((0..5).map(|k| at(72.0 * k as f64, z)));
    v.push(Vector3::new(0.0, 0.0, 1.0));
    let shortest = 4.0 / (10.0 + 2.0 * 5f64.sqrt()).sqrt(); // an icosahedron's edge, unit radius
    let mut mids = Vec::new();
    for i in 0..12 {
        for j in i + 1..12 {
            if ((v[i] - v[j]).norm() - shortest).abs() < 1e-9 {
                mids.push((v[i] + v[j]).normalize());
            }
        }
    }
    v.extend(mids);
    v
}

/// The convex hull's triangles of points in convex position with no four on a plane, by
/// testing every triple (42 points: once, at first use).
fn hull_faces(p: &[Vector3<f64>]) -> Vec<[usize; 3]> {
    let mut faces = Vec::new();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            for k in j + 1..p.len() {
                let n = (p[j] - p[i]).cross(&(p[k] - p[i]));
                let side = |s: f64| p.iter().all(|q| s * (q - p[i]).dot(&n) <= 1e-12);
                if side(1.0) {
                    faces.push([i, j, k]); // every point behind n: n points outward
                } else if side(-1.0) {
                    faces.push([i, k, j]);
                }
            }
        }
    }
    faces
}

fn build_mesh() -> SphereMesh {
    let directions = icosahedron_and_midpoints();
    let faces = hull_faces(&directions);
    let mut edges: Vec<[usize; 2]> = faces
        .iter()
        .flat_map(|f| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]])
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    SphereMesh {
        directions,
        faces,
        edges,
    }
}

/// Signed distance of `p` from the line a -> b, positive on its left (inside a
/// counter-clockwise polygon).
fn left_of(a: &Point2<f64>, b: &Point2<f64>, p: &Point2<f64>) -> f64 {
    let e = b - a;
    (e.x * (p.y - a.y) - e.y * (p.x - a.x)) / e.norm()
}

/// Distance of `p` from the segment a-b.
fn segment_distance(a: &Point2<f64>, b: &Point2<f64>, p: &Point2<f64>) -> f64 {
    let e = b - a;
    let t = if e.norm_squared() > 0.0 {
        ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + e * t)).norm()
}

/// Andrew's monotone chain: the convex hull, counter-clockwise, without collinear points.
fn convex_hull(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let turn = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let reversed: Vec<Point2<f64>> = p.iter().rev().copied().collect();
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in [&p, &reversed] {
        let start = hull.len();
        for q in pass {
            while hull.len() >= start + 2
                && turn(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop(); // the next pass starts with it
    }
    hull
}

/// The ball's mesh projected into a frame: the screen points of its vertices (TinyRenderer's
/// screen, pixels, y up), the outline, and how many pixels a displacement of a vertex by a
/// metre may move it on the screen at most.
#[derive(Debug, Clone)]
pub struct Outline {
    points: Vec<Point2<f64>>,
    hull: Vec<Point2<f64>>,
    /// The faces the renderer draws (front faces above its degenerate-triangle test) and the
    /// ones it may skip (thinner), as screen triangles: sorted once, used for every point.
    drawn: Vec<[Point2<f64>; 3]>,
    thin: Vec<[Point2<f64>; 3]>,
    width: usize,
    height: usize,
    magnification: f64,
}

/// What [`Outline::project`] needs of the camera besides its matrices.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    /// The clipping planes, m: the renderer discards fragments beyond them, in float32.
    pub near: f64,
    pub far: f64,
}

impl Outline {
    /// The mesh of a sphere of `radius` m centred at `centre` (world) and turned by
    /// `orientation`, seen through the OpenGL `view` and `projection` matrices pybullet gets;
    /// None when a vertex lies near or beyond a clipping plane (the renderer decides those
    /// fragments by depth, which this does not model) or a screen point is not finite.
    pub fn project(
        view: &Matrix4<f64>,
        projection: &Matrix4<f64>,
        frame: Frame,
        centre: &Point3<f64>,
        orientation: &UnitQuaternion<f64>,
        radius: f64,
    ) -> Option<Outline> {
        let (hw, hh) = (frame.width as f64 / 2.0, frame.height as f64 / 2.0);
        let focal = (projection[(0, 0)] * hw)
            .abs()
            .max((projection[(1, 1)] * hh).abs());
        let mut points = Vec::with_capacity(42);
        let mut magnification: f64 = 0.0;
        for d in &sphere_mesh().directions {
            let w = centre + orientation * (d * radius);
            let eye = view * Vector4::new(w.x, w.y, w.z, 1.0);
            let depth = -eye.z; // OpenGL's camera looks down -z
            if !(depth > 1.5 * frame.near && depth < 0.999 * frame.far) {
                return None; // also NaN
            }
            let c = projection * eye;
            // the renderer's viewport: normalised device coordinates [-1, 1] onto [0, side]
            let p = Point2::new((c.x / c.w + 1.0) * hw, (c.y / c.w + 1.0) * hh);
            if !(p.x.abs() < 1e6 && p.y.abs() < 1e6) {
                return None; // beyond what float32 screens resolve, or not finite
            }
            points.push(p);
            // off the axis the screen magnifies a displacement by up to f |eye| / depth^2
            magnification = magnification.max(focal * eye.xyz().norm() / (depth * depth));
        }
        let hull = convex_hull(&points);
        let (mut drawn, mut thin) = (Vec::new(), Vec::new());
        for f in &sphere_mesh().faces {
            let [a, b, c] = f.map(|i| points[i]);
            let twice_area = (b - a).perp(&(c - a));
            // the renderer draws front faces only (counter-clockwise on its y-up screen; a
            // seeded exploration found a pixel the back layer covers by 1.6e-3 px left empty)
            if twice_area > MIN_DOUBLE_AREA {
                drawn.push([a, b, c]);
            } else if twice_area.abs() <= MIN_DOUBLE_AREA {
                thin.push([a, b, c]);
            }
        }
        Some(Outline {
            points,
            hull,
            drawn,
            thin,
            width: frame.width,
            height: frame.height,
            magnification,
        })
    }

    /// Signed depth of `p` in the outline: positive inside, the distance to the nearest edge
    /// line.
    fn depth(&self, p: &Point2<f64>) -> f64 {
        let n = self.hull.len();
        (0..n)
            .map(|i| left_of(&self.hull[i], &self.hull[(i + 1) % n], p))
            .fold(f64::INFINITY, f64::min)
    }

    /// How surely the sample point `p` (screen pixels) is decided when the outline may lie
    /// `moved` px from where the model puts it: outside the outline, its distance to it less
    /// `moved`; inside, the same of its depth in the outline, or its least distance to the
    /// edges of the front triangle that holds it deepest if that is less (an inner edge moves
    /// with both triangles that share it, so only their float32 evaluations can disagree
    /// there); 0 or less on an edge or in no drawn triangle.
    pub fn margin(&self, p: &Point2<f64>, moved: f64) -> f64 {
        let depth = self.depth(p);
        if depth <= 0.0 {
            let n = self.hull.len();
            let distance = (0..n)
                .map(|i| segment_distance(&self.hull[i], &self.hull[(i + 1) % n], p))
                .fold(f64::INFINITY, f64::min);
            return distance - moved;
        }
        (depth - moved).min(self.deepest_triangle(p).max(0.0))
    }

    /// The largest, over the triangles TinyRenderer draws, of `p`'s least distance inside one.
    fn deepest_triangle(&self, p: &Point2<f64>) -> f64 {
        self.drawn
            .iter()
            .map(|[a, b, c]| left_of(a, b, p).min(left_of(b, c, p)).min(left_of(c, a, p)))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The frame's sample points decided by less than `within` (their [`Outline::margin`]
    /// for `moved`), with their margins (a point may come twice).
    pub fn undecided(&self, within: f64, moved: f64) -> Vec<(Point2<f64>, f64)> {
        let mut out = Vec::new();
        self.each_undecided(within, moved, |p, m| out.push((p, m)));
        out
    }

    /// The smallest [`Outline::margin`] for `moved` over the frame's sample points, or
    /// `within` if none is smaller.
    pub fn clearance(&self, within: f64, moved: f64) -> f64 {
        let mut least = within;
        self.each_undecided(within, moved, |_, m| least = least.min(m));
        least
    }

    /// Calls `found(p, margin)` on the points of [`Outline::undecided`]. Only points within
    /// `within + moved` of an edge of the mesh, or inside a triangle the renderer may skip,
    /// are visited: every other point is outside the outline by more than that, or inside a
    /// drawn triangle by more.
    fn each_undecided(&self, within: f64, moved: f64, mut found: impl FnMut(Point2<f64>, f64)) {
        let mut keep = |p: Point2<f64>| {
            let m = self.margin(&p, moved);
            if m < within {
                found(p, m);
            }
        };
        let band = within + moved;
        for [i, j] in &sphere_mesh().edges {
            let (a, b) = (self.points[*i], self.points[*j]);
            self.near_segment(&a, &b, band, |p| {
                if segment_distance(&a, &b, &p) < band {
                    keep(p);
                }
            });
        }
        for corners in &self.thin {
            self.in_box(corners, &mut keep);
        }
    }

    /// Calls `visit` on the frame's sample points in the bounding box of `corners`.
    fn in_box(&self, corners: &[Point2<f64>; 3], visit: &mut impl FnMut(Point2<f64>)) {
        let (xs, ys) = (corners.map(|p| p.x), corners.map(|p| p.y));
        let lo = |v: [f64; 3]| {
            v.iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .ceil()
                .max(0.0)
        };
        let hi = |v: [f64; 3], n: usize| {
            v.iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max)
                .min(n as f64 - 1.0)
        };
        let (x0, x1, y1) = (lo(xs), hi(xs, self.width), hi(ys, self.height));
        let mut y = lo(ys);
        while y <= y1 {
            let mut x = x0;
            while x <= x1 {
                visit(Point2::new(x, y));
                x += 1.0;
            }
            y += 1.0;
        }
    }

    /// Calls `visit` on every sample point of the frame within `within` of the segment a-b
    /// (and some a little farther): along its longer axis, the integers of the band about it.
    fn near_segment(
        &self,
        a: &Point2<f64>,
        b: &Point2<f64>,
        within: f64,
        mut visit: impl FnMut(Point2<f64>),
    ) {
        let steep = (b.y - a.y).abs() > (b.x - a.x).abs();
        // work in (major, minor) coordinates
        let swap = |p: &Point2<f64>| if steep { Point2::new(p.y, p.x) } else { *p };
        let (a, b) = (swap(a), swap(b));
        let (major_n, minor_n) = if steep {
            (self.height, self.width)
        } else {
            (self.width, self.height)
        };
        let (lo, hi) = (a.x.min(b.x) - within, a.x.max(b.x) + within);
        let slope = if b.x != a.x {
            (b.y - a.y) / (b.x - a.x)
        } else {
            0.0
        };
        // the band's half-height along the minor axis: within / cos(angle) <= within * sqrt(2)
        let half = within * (1.0 + slope * slope).sqrt();
        let first = lo.ceil().max(0.0);
        let last = hi.floor().min(major_n as f64 - 1.0);
        let mut x = first;
        while x <= last {
            let t = (x - a.x).clamp(a.x.min(b.x) - a.x, a.x.max(b.x) - a.x);
            let y = a.y + t * slope;
            let y_first = (y - half - within).ceil().max(0.0);
            let y_last = (y + half + within).floor().min(minor_n as f64 - 1.0);
            let mut yy = y_first;
            while yy <= y_last {
                visit(if steep {
                    Point2::new(yy, x)
                } else {
                    Point2::new(x, yy)
                });
                yy += 1.0;
            }
            x += 1.0;
        }
    }
}

/// How far, in radians, the directions of Bullet's table may lie from these: its six decimals
/// leave them up to 9.2e-6 rad off the exact icosphere's (measured, normalised as Bullet
/// normalises them).
pub const DIRECTION_ERROR: f64 = 1e-5;

/// The extent of the scene, m (the camera's and the ball's distances from the world's origin,
/// summed), within which the renderer's rounding was measured (the tolerance the env uses).
/// The renderer rounds the view and model matrices to float32, so its outline drifts from the
/// model's as their translations grow: bisected flips put it within 1.05e-4 px of the model's
/// near the origin, 1.44e-4 px with the camera 12 m out and 4.9e-4 px at 40 m. Beyond this
/// extent the clearance is reduced by one float32 epsilon per metre of the excess, magnified
/// to the screen (four to nine times those drifts).
pub const MEASURED_EXTENT: f64 = 5.0;

/// [`Outline::clearance`] of the ball (its centre `ball_position` and orientation
/// `ball_orientation`, pybullet's (x, y, z, w), in the world) in `camera`'s whole frame seen
/// through `view` (column-major, as pybullet gets it) and the camera's projection, less what
/// [`DIRECTION_ERROR`] and a scene beyond [`MEASURED_EXTENT`] may move the outline: the
/// smallest margin by which the renderer's float32 arithmetic decides a pixel of the frame,
/// capped at `within`. None when the model cannot tell (a vertex near or beyond a clipping
/// plane).
pub fn ball_clearance(
    camera: &Camera,
    view: &[f64; 16],
    ball_position: &Point3<f64>,
    ball_orientation: [f64; 4],
    within: f64,
    pixel_centres: bool,
) -> Result<Option<f64>> {
    if !(within > 0.0 && within <= 1.0) {
        return Err(CoreError::new(
            "within",
            format!("must be a number of pixels in (0, 1], got {}", within),
        ));
    }
    if !view.iter().all(|v| v.is_finite()) {
        return Err(CoreError::new(
            "view",
            "must hold 16 finite numbers".to_string(),
        ));
    }
    if !ball_position.iter().all(|v| v.is_finite()) {
        return Err(CoreError::new(
            "ball_position",
            format!("must be finite, got {:?}", ball_position.coords.as_slice()),
        ));
    }
    let orientation = rotation_of(ball_orientation).ok_or_else(|| {
        CoreError::new(
            "ball_orientation",
            format!(
                "must be a finite non-zero quaternion (x, y, z, w), got {:?}",
                ball_orientation
            ),
        )
    })?;
    let view = Matrix4::from_column_slice(view);
    // the camera's position: the view's rotation transposed, applied to minus its translation
    let rotation = view.fixed_view::<3, 3>(0, 0);
    let camera_at = -(rotation.transpose() * view.fixed_view::<3, 1>(0, 3));
    let excess = (camera_at.norm() + ball_position.coords.norm() - MEASURED_EXTENT).max(0.0);
    let p = camera.params();
    let frame = Frame {
        width: camera.width(),
        height: camera.height(),
        near: p.near,
        far: p.far,
    };
    let projection = camera.projection_matrix(pixel_centres);
    let outline = Outline::project(
        &view,
        &projection,
        frame,
        ball_position,
        &orientation,
        p.ball_radius,
    );
    Ok(outline.map(|o| {
        // what the rounding of Bullet's directions and of far translations may move a vertex
        let moved =
            (DIRECTION_ERROR * p.ball_radius + f32::EPSILON as f64 * excess) * o.magnification;
        o.clearance(within, moved)
    }))
}

/// pybullet's quaternion (x, y, z, w) as a rotation (normalised as Bullet normalises it).
pub fn rotation_of(q: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(q[3], q[0], q[1], q[2]);
    (q.norm() > 0.0 && q.norm().is_finite()).then(|| UnitQuaternion::from_quaternion(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    #[test]
    fn the_mesh_is_an_icosphere_of_80_triangles() {
        let m = sphere_mesh();
        assert_eq!(m.directions.len(), 42);
        assert_eq!(m.faces.len(), 80);
        assert_eq!(m.edges.len(), 120);
        assert_eq!(42 - 120 + 80, 2); // Euler: a closed surface of genus 0
        for d in &m.directions {
            assert!((d.norm() - 1.0).abs() < 1e-12, "{:?}", d);
        }
        for f in &m.faces {
            let [a, b, c] = f.map(|i| m.directions[i]);
            let n = (b - a).cross(&(c - a));
            assert!(n.dot(&(a + b + c)) > 0.0, "face {:?} faces inward", f);
        }
        // every direction is a corner of the hull: five or six triangles meet there
        for v in 0..42 {
            let k = m.faces.iter().filter(|f| f.contains(&v)).count();
            assert!(k == 5 || k == 6, "vertex {} in {} faces", v, k);
        }
    }

    #[test]
    fn it_stands_on_a_vertex_with_its_lower_ring_at_minus_36_degrees() {
        let d = &sphere_mesh().directions;
        assert_eq!(d[0], Vector3::new(0.0, 0.0, -1.0));
        assert_eq!(d[11], Vector3::new(0.0, 0.0, 1.0));
        let azimuth = |v: &Vector3<f64>| v.y.atan2(v.x).to_degrees();
        assert!((azimuth(&d[1]) + 36.0).abs() < 1e-12 && (azimuth(&d[2]) + 108.0).abs() < 1e-12);
        assert!(azimuth(&d[6]).abs() < 1e-12 && (d[1].z + 1.0 / 5f64.sqrt()).abs() < 1e-15);
    }

    fn looking_down_x() -> (Matrix4<f64>, Matrix4<f64>) {
        // camera at the origin looking along +x (OpenGL: -z forward), y up in the image = +z
        let mut view = Matrix4::zeros();
        view[(0, 1)] = -1.0; // camera x = -world y
        view[(1, 2)] = 1.0; // camera y = world z
        view[(2, 0)] = -1.0; // camera z = -world x
        view[(3, 3)] = 1.0;
        let (n, f, t) = (0.01, 20.0, 0.5f64);
        let mut p = Matrix4::zeros();
        p[(0, 0)] = 1.0 / t;
        p[(1, 1)] = 1.0 / t;
        p[(2, 2)] = -(f + n) / (f - n);
        p[(2, 3)] = -2.0 * f * n / (f - n);
        p[(3, 2)] = -1.0;
        (view, p)
    }

    const FRAME: Frame = Frame {
        width: 64,
        height: 48,
        near: 0.01,
        far: 20.0,
    };

    fn outline_at(x: f64, y: f64, z: f64, yaw: f64) -> Outline {
        let (v, p) = looking_down_x();
        let q = UnitQuaternion::from_euler_angles(0.3, 0.1, yaw);
        Outline::project(&v, &p, FRAME, &Point3::new(x, y, z), &q, 0.11).unwrap()
    }

    #[test]
    fn near_or_beyond_a_clipping_plane_is_not_modelled() {
        let (v, p) = looking_down_x();
        let q = UnitQuaternion::identity();
        let at = |x: f64| Outline::project(&v, &p, FRAME, &Point3::new(x, 0.0, 0.0), &q, 0.11);
        assert!(at(1.0).is_some());
        assert!(at(-1.0).is_none()); // behind the camera
        assert!(at(0.115).is_none()); // a vertex within 1.5 near planes (0.01 m)
        assert!(at(19.95).is_none() && at(19.8).is_some()); // reaching the far plane
        assert!(at(f64::NAN).is_none());
        // a view that is not rigid: finite matrices, screen points out of any float32 range
        let mut squash = v;
        squash[(0, 0)] = 1e300;
        let o = Outline::project(&squash, &p, FRAME, &Point3::new(1.0, 0.0, 0.0), &q, 0.11);
        assert!(o.is_none());
    }

    #[test]
    fn every_vertex_lies_in_the_outline_and_corners_are_vertices() {
        let o = outline_at(1.0, 0.05, -0.02, 0.4);
        for p in &o.points {
            assert!(
                o.depth(p) >= -1e-9,
                "vertex outside the outline by {}",
                -o.depth(p)
            );
        }
        for c in &o.hull {
            assert!(o.points.contains(c));
        }
        assert!(o.hull.len() >= 8);
    }

    #[test]
    fn margins_on_an_edge_and_far_outside() {
        let o = outline_at(1.0, 0.0, 0.0, 0.0);
        let (a, b) = (o.hull[0], o.hull[1]);
        let mid = Point2::new((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
        assert!(o.margin(&mid, 0.0) < 1e-9 && o.margin(&mid, 1e-3) < 0.0);
        // outside, the margin is the distance to the outline (its nearest corner here)
        let far = Point2::new(-50.0, -50.0);
        let nearest = o
            .hull
            .iter()
            .map(|c| (c - far).norm())
            .fold(f64::INFINITY, f64::min);
        let edges = (0..o.hull.len())
            .map(|i| segment_distance(&o.hull[i], &o.hull[(i + 1) % o.hull.len()], &far))
            .fold(f64::INFINITY, f64::min);
        assert!((o.margin(&far, 0.0) - edges).abs() < 1e-12 && edges <= nearest);
        assert!((o.margin(&far, 0.5) - (edges - 0.5)).abs() < 1e-12);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        // the points the fast path finds undecided (near an edge or in a skippable triangle)
        // against every sample point of the frame, read literally: the same set
        #[test]
        fn undecided_points_are_those_of_the_whole_frame(
            x in 0.4f64..2.5, y in -0.3f64..0.3, z in -0.25f64..0.25, yaw in -3.2f64..3.2,
            log_within in (1e-4f64).ln()..(0.5f64).ln(),
            moved in prop_oneof![Just(0.0), 0.0f64..1e-3],
        ) {
            let within = log_within.exp();
            let o = outline_at(x, y, z, yaw);
            let mut slow = Vec::new();
            for i in 0..o.height {
                for j in 0..o.width {
                    let p = Point2::new(j as f64, i as f64);
                    if o.margin(&p, moved) < within {
                        slow.push((j, i));
                    }
                }
            }
            let mut fast: Vec<(usize, usize)> = o
                .undecided(within, moved)
                .iter()
                .map(|(p, _)| (p.x as usize, p.y as usize))
                .collect();
            fast.sort_unstable();
            fast.dedup();
            slow.sort_unstable();
            prop_assert_eq!(fast, slow);
        }

        #[test]
        fn inside_points_are_in_a_triangle(
            x in 0.4f64..2.5, yaw in -3.2f64..3.2, u in 0.0f64..1.0, v in 0.0f64..1.0,
        ) {
            // a point inside the outline lies inside some drawn triangle (the front faces
            // cover the outline)
            let o = outline_at(x, 0.0, 0.0, yaw);
            let h = &o.hull;
            let c = h.iter().fold(Vector2::zeros(), |s, p| s + p.coords) / h.len() as f64;
            let k = ((u * h.len() as f64) as usize).min(h.len() - 1);
            let on = h[k] + (h[(k + 1) % h.len()] - h[k]) * v;
            let p = Point2::from(c + (on.coords - c) * 0.9);
            prop_assert!(o.deepest_triangle(&p) > 0.0);
        }

        // a point decided by a margin m keeps its side when every vertex moves by less: the
        // margin means what it says
        #[test]
        fn a_margin_survives_moving_the_vertices_by_less(
            x in 0.4f64..2.5, yaw in -3.2f64..3.2, px in 0.0f64..64.0, py in 0.0f64..48.0,
            seed in 0u64..1000,
        ) {
            let o = outline_at(x, 0.0, 0.0, yaw);
            let p = Point2::new(px.floor(), py.floor());
            let m = o.margin(&p, 0.0);
            prop_assume!(m > 1e-6);
            let inside = o.depth(&p) > 0.0;
            let mut jiggled = o.clone();
            let mut k = seed;
            for q in jiggled.points.iter_mut() {
                k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let angle = (k >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
                *q += Vector2::new(angle.cos(), angle.sin()) * (0.99 * m);
            }
            jiggled.hull = convex_hull(&jiggled.points);
            prop_assert_eq!(jiggled.depth(&p) > 0.0, inside);
            if inside {
                // the front triangle that held it deepest still holds it
                let inner = |o: &Outline, f: &[usize; 3]| {
                    let [a, b, c] = f.map(|i| o.points[i]);
                    left_of(&a, &b, &p).min(left_of(&b, &c, &p)).min(left_of(&c, &a, &p))
                };
                let faces = &sphere_mesh().faces;
                let deepest = faces.iter().max_by(|f, g| inner(&o, f).total_cmp(&inner(&o, g)));
                prop_assert!(inner(&jiggled, deepest.unwrap()) > 0.0);
            }
        }
    }

    fn paper_camera_view() -> (Camera, [f64; 16]) {
        let cam = Camera::new(crate::camera::CameraParams::default()).unwrap();
        let view = cam.view_matrix(
            &Point3::new(0.0, 0.0, 0.05),
            &nalgebra::Matrix3::identity(),
            0.05,
        );
        let mut v = [0.0; 16];
        v.copy_from_slice(view.as_slice());
        (cam, v)
    }

    #[test]
    fn clearance_of_the_paper_camera() {
        let (cam, view) = paper_camera_view();
        let q = [0.1, 0.2, 0.3, 0.9];
        let far_ahead = Point3::new(1.5, 0.02, 0.11);
        let c = ball_clearance(&cam, &view, &far_ahead, q, 0.4, true)
            .unwrap()
            .unwrap();
        // the same as the outline's own, less the allowance for Bullet's directions
        let frame = Frame {
            width: cam.width(),
            height: cam.height(),
            near: 0.01,
            far: 20.0,
        };
        let o = Outline::project(
            &Matrix4::from_column_slice(&view),
            &cam.projection_matrix(true),
            frame,
            &far_ahead,
            &rotation_of(q).unwrap(),
            0.11,
        )
        .unwrap();
        let moved = DIRECTION_ERROR * 0.11 * o.magnification;
        assert!(moved > 0.0 && moved < 1e-3, "{}", moved);
        assert_eq!(c, o.clearance(0.4, moved));
        assert!(c <= o.clearance(0.4, 0.0));
        // the camera and the ball 30 m out: the same image, less clearance
        let mut far_view = Matrix4::from_column_slice(&view);
        let shift = far_view.fixed_view::<3, 3>(0, 0) * Vector3::new(30.0, 0.0, 0.0);
        for k in 0..3 {
            far_view[(k, 3)] -= shift[k];
        }
        let mut v = [0.0; 16];
        v.copy_from_slice(far_view.as_slice());
        let out = far_ahead + Vector3::new(30.0, 0.0, 0.0);
        let c_far = ball_clearance(&cam, &v, &out, q, 0.4, true)
            .unwrap()
            .unwrap();
        let extra =
            (f32::EPSILON as f64) * (out.coords.norm() + 30.0 - MEASURED_EXTENT) * o.magnification;
        let want = o.clearance(0.4, moved + extra);
        assert!(
            (c_far - want).abs() < 1e-9 && c_far < c,
            "{} {}",
            c_far,
            want
        );
    }

    #[test]
    fn clearance_rejects_bad_arguments() {
        let (cam, view) = paper_camera_view();
        let p = Point3::new(1.5, 0.0, 0.11);
        let q = [0.0, 0.0, 0.0, 1.0];
        for within in [0.0, -1.0, 1.5, f64::NAN] {
            assert_eq!(
                ball_clearance(&cam, &view, &p, q, within, true)
                    .unwrap_err()
                    .arg,
                "within"
            );
        }
        let mut bad = view;
        bad[3] = f64::INFINITY;
        assert_eq!(
            ball_clearance(&cam, &bad, &p, q, 0.1, true)
                .unwrap_err()
                .arg,
            "view"
        );
        let e = ball_clearance(&cam, &view, &p, [0.0; 4], 0.1, true).unwrap_err();
        assert_eq!(e.arg, "ball_orientation");
        let nan = Point3::new(f64::NAN, 0.0, 0.11);
        let e = ball_clearance(&cam, &view, &nan, q, 0.1, true).unwrap_err();
        assert_eq!(e.arg, "ball_position");
    }

    #[test]
    fn quaternions_of_pybullet() {
        let q = rotation_of([0.0, 0.0, 0.0, 2.0]).unwrap();
        assert!((q.angle()).abs() < 1e-15);
        assert!(rotation_of([0.0; 4]).is_none());
        assert!(rotation_of([f64::NAN, 0.0, 0.0, 1.0]).is_none());
    }
}
