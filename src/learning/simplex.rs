//! Simplex interpolation on a grid: the Kuhn (Freudenthal) triangulation of every hyper cube
//! into n! simplices (Davies, NIPS 1996; Munos and Moore, 2002). A query touches the n + 1
//! vertices of the simplex holding it instead of the 2^n of its cube, in O(n log n).
//!
//! With f the local coordinates of x in its cell (each in [0, 1], footnote 1's unit length)
//! and the axes sorted by f descending (p1, ..., pn), the simplex's vertices are v0 = the
//! cell's lower corner and v_k = v_(k-1) + e_(pk), with barycentric weights 1 - f_p1,
//! f_p1 - f_p2, ..., f_p(n-1) - f_pn, f_pn. They are non-negative and sum to one (eq. 4
//! holds), are exact at vertices and reproduce x (linear precision); on a face shared by two
//! simplices (f_pk = f_p(k+1)) the weight of the vertex where they differ is 0, so the
//! interpolation is continuous. Equal f are ordered by axis, which only picks one of the
//! simplices sharing that face.

use crate::learning::grid::MAX_AXES;

/// The n + 1 contribution values of the simplex holding a point, from its cell on each axis:
/// `lower[k]` (the cell's lower vertex on axis k), `f[k]` (local coordinate) and the grid's
/// `strides`. `idx` and `w` take n + 1 values, v0 first.
#[inline]
pub fn weights_into(
    lower: &[usize],
    f: &[f64],
    strides: &[usize],
    idx: &mut [usize],
    w: &mut [f64],
) {
    let n = f.len();
    // f descending, ties by axis, so the simplex is deterministic. Each axis's place is the
    // number of axes before it in that order (the axes before it with f >= f_a, those after
    // it with f > f_a): n^2 comparisons without a branch, cheaper than a sort whose branches
    // follow the data (n is at most 16; measured in examples/simplex_cost.rs).
    let mut order = [0usize; MAX_AXES];
    let order = &mut order[..n];
    for (a, &fa) in f.iter().enumerate() {
        let before = f[..a].iter().filter(|&&fb| fb >= fa).count();
        let after = f[a + 1..].iter().filter(|&&fb| fb > fa).count();
        order[before + after] = a;
    }
    let mut v: usize = lower.iter().zip(strides).map(|(l, s)| l * s).sum();
    let mut above = 1.0; // f of the previous axis in the order (1 for v0)
    for (k, &p) in order.iter().enumerate() {
        idx[k] = v;
        w[k] = above - f[p];
        above = f[p];
        v += strides[p];
    }
    idx[n] = v;
    w[n] = above;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::grid::tests::{
        arb_grid_and_point_of, assert_exact_at_vertex, assert_linear_precision,
        assert_partition_of_unity,
    };
    use crate::learning::grid::{Grid, Interpolation};
    use proptest::prelude::*;

    fn arb_grid_and_point() -> impl Strategy<Value = (Grid, Vec<f64>)> {
        arb_grid_and_point_of(1..7, Interpolation::Simplex)
    }

    fn dense(g: &Grid, x: &[f64]) -> Vec<f64> {
        let (idx, w) = g.weights(x);
        let mut d = vec![0.0; g.len()];
        for (i, wi) in idx.into_iter().zip(w) {
            d[i] += wi;
        }
        d
    }

    proptest! {
        #[test]
        fn weights_are_a_partition_of_unity_over_n_plus_one_vertices((g, x) in arb_grid_and_point()) {
            assert_partition_of_unity(&g, &x)?; // eq. (4) holds
            let (mut idx, _) = g.weights(&x);
            idx.sort();
            idx.dedup();
            prop_assert_eq!(idx.len(), g.ndim() + 1, "distinct vertices");
        }

        #[test]
        fn linear_precision_and_exact_vertices((g, x) in arb_grid_and_point(), pick in any::<prop::sample::Index>()) {
            assert_linear_precision(&g, &x)?;
            assert_exact_at_vertex(&g, pick.index(g.len()))?;
        }

        #[test]
        fn continuous_across_simplex_faces((g, x) in arb_grid_and_point(), a in 0usize..6, b in 0usize..6, eps in 1e-9f64..1e-6) {
            // Put x on the face f_a = f_b (when a != b), then step off it either way.
            let n = g.ndim();
            let (a, b) = (a % n, b % n);
            let mut x = x;
            for (k, v) in x.iter_mut().enumerate() {
                let p = &g.axes()[k];
                *v = v.clamp(p[0], p[p.len() - 1]);
            }
            let cell = |k: usize, v: f64| {
                let p = &g.axes()[k];
                let j = p.partition_point(|&q| q <= v).clamp(1, p.len() - 1) - 1;
                (p[j], p[j + 1] - p[j])
            };
            let (lo_a, wa) = cell(a, x[a]);
            let (lo_b, wb) = cell(b, x[b]);
            let f = ((x[a] - lo_a) / wa).clamp(0.1, 0.9);
            x[a] = lo_a + f * wa;
            x[b] = lo_b + f * wb;
            let mut up = x.clone();
            up[a] += eps * wa;
            let mut down = x.clone();
            down[a] -= eps * wa;
            let (du, dd, dx) = (dense(&g, &up), dense(&g, &down), dense(&g, &x));
            for i in 0..g.len() {
                prop_assert!((du[i] - dx[i]).abs() <= 2.0 * eps + 1e-12);
                prop_assert!((dd[i] - dx[i]).abs() <= 2.0 * eps + 1e-12);
            }
        }

        #[test]
        fn dominant_is_the_largest_weight_lowest_index_on_ties((g, x) in arb_grid_and_point()) {
            let (idx, w) = g.weights(&x);
            let (d, wd) = g.dominant(&x);
            let best = w.iter().cloned().fold(f64::MIN, f64::max);
            prop_assert_eq!(wd, best);
            let lowest = idx.iter().zip(&w).filter(|(_, &v)| v == best).map(|(&i, _)| i).min().unwrap();
            prop_assert_eq!(d, lowest);
        }
    }

    #[test]
    fn two_dimensional_cell_splits_along_the_diagonal() {
        // f = (0.25, 0.75): axis 1 first, so v0 = 0, v1 = 0 + e_1 (stride 1), v2 = v1 + e_0.
        let (mut idx, mut w) = ([0; 3], [0.0; 3]);
        weights_into(&[0, 0], &[0.25, 0.75], &[2, 1], &mut idx, &mut w);
        assert_eq!(idx, [0, 1, 3]);
        assert_eq!(w, [0.25, 0.5, 0.25]);
    }
}
