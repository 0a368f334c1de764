//! Colour segmentation: the orange ball's pixels in a rendered frame, or in a window of one
//! read in the frame's coordinates.

use ndarray::{ArrayView3, Axis};

use super::sphere::Tally;
use super::{BallImage, Window};
use crate::error::{CoreError, Result};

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
    use crate::vision::testing::close;
    use nalgebra::Point2;
    use ndarray::{s, Array3};
    use proptest::prelude::*;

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
