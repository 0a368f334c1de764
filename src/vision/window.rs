//! Windows of the image: the whole-pixel rectangle sure to hold every pixel of the ball, for
//! rendering only that part of the frame, and the test that no pixel of the frame can hold it.

use nalgebra::Point3;

use super::sphere::{PixelBox, Silhouette};
use super::{Camera, MAX_SIDE};
use crate::error::{CoreError, Result};
use crate::input::check_margin;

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
    pub(super) fn fits(&self, frame_width: usize, frame_height: usize) -> bool {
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

impl Camera {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{ball_at, cam};
    use nalgebra::Vector3;
    use proptest::prelude::*;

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

    proptest! {
        // pixel loops run unoptimised under `cargo test`: fewer, still random, cases
        #![proptest_config(ProptestConfig::with_cases(64))]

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
    }
}
