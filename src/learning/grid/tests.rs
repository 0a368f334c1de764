use super::*;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

fn paper_state_grid() -> Grid {
    Grid::uniform(&[0.0, 0.0], &[256.0, 220.0], &[9, 9]).unwrap()
}

#[test]
fn flat_index_is_c_order() {
    let g = Grid::uniform(&[0.0, 0.0, 0.0], &[1.0, 2.0, 3.0], &[2, 3, 4]).unwrap();
    let mut v = [0.0; 3];
    g.vertex_into(12 + 2 * 4 + 3, &mut v);
    assert_eq!(v, [1.0, 2.0, 3.0]);
    assert_eq!(g.len(), 24);
}

#[test]
fn paper_example_two_dimensional_areas() {
    // Fig. 1: the four areas of the boxes diagonal to each vertex.
    let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[2, 2]).unwrap();
    let (idx, w) = g.weights(&[0.25, 0.75]);
    assert_eq!(idx, vec![0, 1, 2, 3]);
    let expect = [0.75 * 0.25, 0.75 * 0.75, 0.25 * 0.25, 0.25 * 0.75];
    for (a, b) in w.iter().zip(expect) {
        assert!((a - b).abs() < 1e-15);
    }
}

#[test]
fn outside_is_clamped() {
    let g = paper_state_grid();
    assert_eq!(g.weights(&[-10.0, 300.0]), g.weights(&[0.0, 220.0]));
}

#[test]
fn uneven_cells_use_their_own_width() {
    let g = Grid::from_points(vec![vec![0.0, 1.0, 5.0]]).unwrap();
    let (idx, w) = g.weights(&[2.0]);
    assert_eq!(idx, vec![1, 2]);
    assert!((w[0] - 0.75).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
}

#[test]
fn rejects_bad_grids() {
    assert_eq!(Grid::uniform(&[0.0], &[1.0], &[1]).unwrap_err().arg, "num");
    assert_eq!(Grid::uniform(&[1.0], &[1.0], &[3]).unwrap_err().arg, "low");
    assert_eq!(
        Grid::uniform(&[0.0], &[f64::NAN], &[3]).unwrap_err().arg,
        "high"
    );
    assert_eq!(
        Grid::uniform(&[0.0], &[1.0, 2.0], &[3]).unwrap_err().arg,
        "high"
    );
    assert_eq!(
        Grid::from_points(vec![vec![0.0, 2.0, 1.0]])
            .unwrap_err()
            .arg,
        "points"
    );
    assert_eq!(Grid::from_points(vec![]).unwrap_err().arg, "points");
    assert!(Grid::from_points(vec![vec![0.0, 1.0]; MAX_AXES + 1]).is_err());
}

#[test]
fn dominant_ties_go_to_lowest_index() {
    let g = Grid::uniform(&[0.0], &[1.0], &[2]).unwrap();
    assert_eq!(g.dominant(&[0.5]), (0, 0.5));
    assert_eq!(g.dominant(&[0.50001]).0, 1);
}

/// Grids of `axes` axes with 2-6 uneven breakpoints each, interpolated as `kind`.
fn arb_grid_of(axes: std::ops::Range<usize>, kind: Interpolation) -> impl Strategy<Value = Grid> {
    prop::collection::vec(
        prop::collection::vec(0.01f64..3.0, 1..6).prop_map(|gaps| {
            let mut pts = vec![-1.0];
            for g in gaps {
                let last = *pts.last().unwrap();
                pts.push(last + g);
            }
            pts
        }),
        axes,
    )
    .prop_map(move |axes| {
        Grid::from_points(axes)
            .unwrap()
            .with_interpolation(kind)
            .unwrap()
    })
}

/// Such a grid and a point in and around its box.
fn arb_grid_and_point_of(
    axes: std::ops::Range<usize>,
    kind: Interpolation,
) -> impl Strategy<Value = (Grid, Vec<f64>)> {
    arb_grid_of(axes, kind).prop_flat_map(|g| {
        let n = g.ndim();
        (Just(g), prop::collection::vec(-3.0f64..20.0, n))
    })
}

/// Eq. (3)-(4): non-negative contribution values of vertices of the grid summing to one.
fn assert_partition_of_unity(g: &Grid, x: &[f64]) -> std::result::Result<(), TestCaseError> {
    let (idx, w) = g.weights(x);
    prop_assert_eq!(idx.len(), g.contributions());
    prop_assert!(w.iter().all(|&v| v >= 0.0));
    prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    prop_assert!(idx.iter().all(|&i| i < g.len()));
    Ok(())
}

/// Interpolating the vertices' coordinates returns the (clamped) input.
fn assert_linear_precision(g: &Grid, x: &[f64]) -> std::result::Result<(), TestCaseError> {
    let (idx, w) = g.weights(x);
    let mut v = vec![0.0; g.ndim()];
    let mut sum = vec![0.0; g.ndim()];
    for (&i, &wi) in idx.iter().zip(&w) {
        g.vertex_into(i, &mut v);
        for k in 0..g.ndim() {
            sum[k] += wi * v[k];
        }
    }
    let (lo, hi) = (g.low(), g.high());
    for k in 0..g.ndim() {
        prop_assert!((sum[k] - x[k].clamp(lo[k], hi[k])).abs() < 1e-9);
    }
    Ok(())
}

/// At vertex i the contribution is exactly e_i, and i dominates with value one.
fn assert_exact_at_vertex(g: &Grid, i: usize) -> std::result::Result<(), TestCaseError> {
    let mut v = vec![0.0; g.ndim()];
    g.vertex_into(i, &mut v);
    let (idx, w) = g.weights(&v);
    for (&j, &wj) in idx.iter().zip(&w) {
        prop_assert_eq!(wj, if j == i { 1.0 } else { 0.0 });
    }
    prop_assert_eq!(g.dominant(&v), (i, 1.0));
    Ok(())
}

fn arb_grid() -> impl Strategy<Value = Grid> {
    arb_grid_of(1..5, Interpolation::Multilinear)
}

fn arb_grid_and_point() -> impl Strategy<Value = (Grid, Vec<f64>)> {
    arb_grid_and_point_of(1..5, Interpolation::Multilinear)
}

proptest! {
    #[test]
    fn weights_are_a_partition_of_unity((g, x) in arb_grid_and_point()) {
        assert_partition_of_unity(&g, &x)?;
        let (idx, _) = g.weights(&x);
        prop_assert!(idx.windows(2).all(|p| p[0] < p[1]));
    }

    #[test]
    fn weights_reproduce_the_input((g, x) in arb_grid_and_point()) {
        assert_linear_precision(&g, &x)?;
    }

    #[test]
    fn every_vertex_has_contribution_exactly_one(g in arb_grid(), pick in any::<prop::sample::Index>()) {
        assert_exact_at_vertex(&g, pick.index(g.len()))?;
    }

    #[test]
    fn dominant_is_the_largest_weight((g, x) in arb_grid_and_point()) {
        let (idx, w) = g.weights(&x);
        let (d, wd) = g.dominant(&x);
        let best = w.iter().cloned().fold(f64::MIN, f64::max);
        prop_assert!((wd - best).abs() < 1e-12);
        let pos = idx.iter().position(|&i| i == d).unwrap();
        prop_assert!((w[pos] - best).abs() < 1e-12);
    }

    #[test]
    fn uniform_matches_explicit_points(num in prop::collection::vec(2usize..7, 1..4), x in prop::collection::vec(-0.5f64..1.5, 3)) {
        let n = num.len();
        let lo = vec![0.0; n];
        let hi: Vec<f64> = (0..n).map(|k| 1.0 + k as f64).collect();
        let g = Grid::uniform(&lo, &hi, &num).unwrap();
        let h = Grid::from_points(g.axes().to_vec()).unwrap();
        let (i1, w1) = g.weights(&x[..n]);
        let (i2, w2) = h.weights(&x[..n]);
        prop_assert_eq!(i1, i2);
        for (a, b) in w1.iter().zip(&w2) { prop_assert!((a - b).abs() < 1e-15); }
    }
}

/// The Kuhn simplex interpolation (`crate::learning::simplex`) through the grid.
mod simplex {
    use super::{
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
}
