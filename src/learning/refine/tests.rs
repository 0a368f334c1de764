use super::rule::product;
use super::*;
use crate::input::ArrayRef;
use crate::learning::grid::{interval, strides_of, Grid};
use proptest::prelude::*;

/// Representative actions of a 1-D action grid -1, 0, 1.
const ACTIONS_1D: [f64; 3] = [-1.0, 0.0, 1.0];

/// A table whose best action at a vertex is `+1` left of `switch` and `-1` right of it,
/// with values falling off linearly with the distance from the switch (1-D actions).
fn switch_table(grid: &Grid, axis: usize, switch: f64) -> Vec<f64> {
    let mut x = vec![0.0; grid.ndim()];
    (0..grid.len())
        .flat_map(|i| {
            grid.vertex_into(i, &mut x);
            let s = (switch - x[axis]).signum() * (switch - x[axis]).abs().min(1.0);
            vec![-s, 0.0, s]
        })
        .collect()
}

fn uniform_data(grid: &Grid, per_axis: usize) -> Vec<f64> {
    let (lo, hi) = (grid.low(), grid.high());
    let n = grid.ndim();
    let ranges: Vec<Vec<usize>> = (0..n).map(|_| (0..per_axis).collect()).collect();
    product(&ranges)
        .into_iter()
        .flat_map(|c| {
            (0..n)
                .map(|k| lo[k] + (hi[k] - lo[k]) * (c[k] as f64 + 0.5) / per_axis as f64)
                .collect::<Vec<_>>()
        })
        .collect()
}

fn opts(threshold: f64, min: i64) -> RefineOptions {
    RefineOptions::new(threshold, min, 1 << 20).unwrap()
}

#[test]
fn greedy_ties_go_to_the_lowest_action_and_gap_is_best_minus_second() {
    assert_eq!(best_and_gap(&[1.0, 3.0, 3.0, 2.0]), (1, 0.0));
    assert_eq!(best_and_gap(&[0.5, -1.0, 0.25]), (0, 0.25));
    assert_eq!(best_and_gap(&[7.0]), (0, f64::INFINITY));
}

#[test]
fn measure_reports_distance_and_crossing_on_a_one_dimensional_switch() {
    let g = Grid::uniform(&[0.0], &[1.0], &[5]).unwrap();
    let q = switch_table(&g, 0, 0.6);
    let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
    let d = discontinuities(&g, &t);
    assert_eq!(d.best, vec![2, 2, 2, 0, 0]);
    assert_eq!(d.edges.len(), 4);
    let hit: Vec<&Edge> = d.edges.iter().filter(|e| e.distance > 0.0).collect();
    assert_eq!(hit.len(), 1);
    assert_eq!((hit[0].lower, hit[0].upper), (2, 3));
    assert!((hit[0].distance - 1.0).abs() < 1e-12);
    // Q(., +1) = 0.6 - x on this edge, Q(., -1) = x - 0.6: they cross at x = 0.6.
    assert!((g.low()[0] + 0.5 + 0.25 * hit[0].crossing - 0.6).abs() < 1e-12);
    assert!((d.gap[2] - 0.1).abs() < 1e-12);
}

#[test]
fn refinement_puts_breakpoints_at_the_switch_in_one_two_and_three_dimensions() {
    for n in 1..=3 {
        let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![5; n]).unwrap();
        let switch = 0.6;
        let axis = n - 1;
        let q = switch_table(&g, axis, switch);
        let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let data = uniform_data(&g, 24);
        let r = refine(&g, &t, &data, &opts(0.5, 2)).unwrap();
        assert!(!r.insertions.is_empty(), "{n}-D: nothing inserted");
        for ins in &r.insertions {
            assert_eq!(ins.axis, axis);
            assert!((ins.position - switch).abs() < 0.03, "{n}-D: {ins:?}");
        }
        for k in 0..n {
            let want = if k == axis { 6 } else { 5 };
            assert_eq!(r.grid.axes()[k].len(), want, "{n}-D axis {k}");
        }
    }
}

#[test]
fn a_table_without_discontinuity_leaves_the_grid_unchanged() {
    for n in 1..=3 {
        let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![4; n]).unwrap();
        let q: Vec<f64> = (0..g.len())
            .flat_map(|i| vec![-1.0 - i as f64, 1.0 + 0.01 * i as f64, -1.0])
            .collect();
        let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let r = refine(&g, &t, &uniform_data(&g, 6), &opts(0.0, 1)).unwrap();
        assert_eq!(r.discontinuous_edges, 0);
        assert!(r.insertions.is_empty());
        assert_eq!(r.grid, g);
    }
}

#[test]
fn a_spike_gets_a_box_on_every_axis() {
    // 2-D, 5 x 5 vertices; every vertex wants +1 except the centre, which wants -1.
    let g = Grid::uniform(&[0.0, 0.0], &[4.0, 4.0], &[5, 5]).unwrap();
    let q: Vec<f64> = (0..g.len())
        .flat_map(|i| {
            if i == 12 {
                vec![1.0, 0.0, 0.9]
            } else {
                vec![0.0, 0.0, 1.0]
            }
        })
        .collect();
    let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
    let data = uniform_data(&g, 37);
    let mut last = 0.0;
    for min in [1, 4, 9, 14] {
        let r = refine(&g, &t, &data, &opts(0.5, min)).unwrap();
        assert_eq!(r.spikes, 1);
        assert_eq!(r.insertions.len(), 4, "min {min}");
        let d = (r.insertions[0].position - 2.0).abs();
        for ins in &r.insertions {
            assert_eq!(ins.cause, Cause::Spike { vertex: 12 });
            assert!(
                ((ins.position - 2.0).abs() - d).abs() < 1e-12,
                "not a box: {ins:?}"
            );
        }
        assert!((0.1 - 1e-12..=0.5 + 1e-12).contains(&d));
        assert!(
            d >= last,
            "a larger min_experiences cannot give a smaller box"
        );
        last = d;
        // The four cells at the centre hold min_experiences each.
        let counts = cell_counts(&r.grid, &data).unwrap();
        let cells: Vec<usize> = r.grid.shape().iter().map(|s| s - 1).collect();
        let at = |k: usize, x: f64| r.grid.axes()[k].iter().position(|&p| p == x).unwrap();
        let (cx, cy) = (at(0, 2.0), at(1, 2.0));
        for (i, j) in [(cx - 1, cy - 1), (cx - 1, cy), (cx, cy - 1), (cx, cy)] {
            assert!(counts[i * cells[1] + j] >= min as usize, "min {min}");
        }
    }
    assert!(
        last > 0.1,
        "the largest min_experiences should need more than the smallest box"
    );
}

#[test]
fn no_supported_cell_is_made_thin_and_targets_stay_supported() {
    // Data only in the left half of a 1-D line: the switch at 0.3 is refined, one at 0.8
    // (no data) is not.
    let g = Grid::uniform(&[0.0], &[1.0], &[5]).unwrap();
    let q: Vec<f64> = [1.0, 1.0, -1.0, -1.0, 1.0]
        .iter()
        .flat_map(|&s| vec![-s, 0.0, s])
        .collect();
    let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
    let data: Vec<f64> = (0..50).map(|i| 0.01 * i as f64).collect();
    let r = refine(&g, &t, &data, &opts(0.5, 5)).unwrap();
    assert!(r
        .insertions
        .iter()
        .all(|ins| ins.position < 0.5 && matches!(ins.cause, Cause::Edge { .. })));
    assert_eq!(r.insertions.len(), 1);
}

#[test]
fn refinement_stops_at_the_vertex_cap() {
    let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[5, 5]).unwrap();
    let q = switch_table(&g, 1, 0.6);
    let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
    let data = uniform_data(&g, 20);
    let capped = RefineOptions::new(0.5, 1, 29).unwrap();
    assert!(refine(&g, &t, &data, &capped)
        .unwrap()
        .insertions
        .is_empty());
    let room = RefineOptions::new(0.5, 1, 30).unwrap();
    assert_eq!(refine(&g, &t, &data, &room).unwrap().grid.len(), 30);
}

#[test]
fn bad_arguments_are_named() {
    let g = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[3, 3]).unwrap();
    assert_eq!(
        RefineOptions::new(-0.1, 1, 10).unwrap_err().arg,
        "threshold"
    );
    assert_eq!(
        RefineOptions::new(f64::NAN, 1, 10).unwrap_err().arg,
        "threshold"
    );
    assert_eq!(
        RefineOptions::new(0.1, 0, 10).unwrap_err().arg,
        "min_experiences"
    );
    assert_eq!(
        RefineOptions::new(0.1, -3, 10).unwrap_err().arg,
        "min_experiences"
    );
    assert_eq!(
        RefineOptions::new(0.1, 1, 0).unwrap_err().arg,
        "max_vertices"
    );
    assert_eq!(check_data(&g, &[]).unwrap_err().arg, "data");
    assert_eq!(check_data(&g, &[0.5, 0.5, 0.5]).unwrap_err().arg, "data");
    assert_eq!(check_data(&g, &[0.5, f64::NAN]).unwrap_err().arg, "data");
    let shape3 = [2, 3];
    let bad = ArrayRef::new(&[0.0; 6], &shape3);
    assert_eq!(data_from_array(&g, bad).unwrap_err().arg, "data");
    let q = vec![0.0; 9 * 3];
    assert_eq!(
        TableView::new(&g, &q[..26], &ACTIONS_1D, 1)
            .unwrap_err()
            .arg,
        "q"
    );
    assert_eq!(
        TableView::new(&g, &q, &ACTIONS_1D[..2], 1).unwrap_err().arg,
        "q"
    );
    let mut nan = q.clone();
    nan[4] = f64::NAN;
    assert_eq!(
        TableView::new(&g, &nan, &ACTIONS_1D, 1).unwrap_err().arg,
        "q"
    );
    let line = Grid::uniform(&[0.0], &[1.0], &[3]).unwrap();
    assert_eq!(transfer(&g, &q, &line).unwrap_err().arg, "state_grid");
    assert_eq!(transfer(&g, &q[..26], &g).unwrap_err().arg, "q");
}

/// Literal eq. (5) at x for representative action j: the dense sum over all vertices.
fn literal_q(old: &Grid, q: &[f64], cols: usize, x: &[f64], j: usize) -> f64 {
    let (idx, w) = old.weights(x);
    let mut dense = vec![0.0; old.len()];
    for (&i, &wi) in idx.iter().zip(&w) {
        dense[i] = wi;
    }
    (0..old.len()).map(|i| dense[i] * q[i * cols + j]).sum()
}

/// 2-5 distinct breakpoints from a grid of 0.05 over [-1, 7].
fn arb_axis() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::btree_set(0u16..160, 2..6).prop_map(|set| {
        set.into_iter()
            .map(|i| -1.0 + 0.05 * f64::from(i))
            .collect()
    })
}

fn arb_refined() -> impl Strategy<Value = (Grid, Grid, Vec<f64>)> {
    prop::collection::vec(arb_axis(), 1..4).prop_flat_map(|axes| {
        let old = Grid::from_points(axes.clone()).unwrap();
        let n = old.ndim();
        (
            Just(old.clone()),
            prop::collection::vec(prop::collection::vec(0.01f64..0.99, 0..3), n),
            prop::collection::vec(-5.0f64..5.0, old.len() * 2),
        )
            .prop_map(move |(old, fracs, q)| {
                let axes: Vec<Vec<f64>> = old
                    .axes()
                    .iter()
                    .zip(&fracs)
                    .map(|(a, f)| {
                        let mut pts = a.clone();
                        for (i, &t) in f.iter().enumerate() {
                            let j = i % (a.len() - 1);
                            pts.push(a[j] + t * (a[j + 1] - a[j]));
                        }
                        pts.sort_by(f64::total_cmp);
                        pts.dedup();
                        pts
                    })
                    .collect();
                (old, Grid::from_points(axes).unwrap(), q)
            })
    })
}

proptest! {
    #[test]
    fn transfer_is_exact_on_old_vertices_and_eq5_elsewhere((old, new, q) in arb_refined()) {
        let out = transfer(&old, &q, &new).unwrap();
        let mut x = vec![0.0; new.ndim()];
        for i in 0..new.len() {
            new.vertex_into(i, &mut x);
            let same = (0..old.len()).find(|&v| {
                let mut y = vec![0.0; old.ndim()];
                old.vertex_into(v, &mut y);
                y == x
            });
            for j in 0..2 {
                match same {
                    Some(v) => prop_assert_eq!(out[i * 2 + j], q[v * 2 + j]),
                    None => prop_assert!((out[i * 2 + j] - literal_q(&old, &q, 2, &x, j)).abs() < 1e-12),
                }
            }
        }
    }

    #[test]
    fn contribution_values_sum_to_one_on_refined_grids(
        (old, new, q) in arb_refined(),
        x in prop::collection::vec(-2.0f64..12.0, 3),
    ) {
        let _ = (old, q);
        let (idx, w) = new.weights(&x[..new.ndim()]);
        prop_assert!(w.iter().all(|&v| v >= 0.0));
        prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12); // eq. (4)
        prop_assert!(idx.iter().all(|&i| i < new.len()));
    }

    #[test]
    fn refinement_never_makes_a_supported_cell_thin(
        n in 1usize..4,
        num in 3usize..6,
        seed in any::<u64>(),
        min in 1i64..12,
        threshold in 0.0f64..0.8,
        skew in 0.2f64..1.0,
    ) {
        let g = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![num; n]).unwrap();
        // Random table, data crowded towards the low corner (some cells thin or empty).
        let mut s = seed | 1;
        let mut next = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 11) as f64 / (1u64 << 53) as f64 };
        let q: Vec<f64> = (0..g.len() * 3).map(|_| next()).collect();
        let data: Vec<f64> = (0..300 * n).map(|_| next().powf(1.0 / skew)).collect();
        let t = TableView::new(&g, &q, &ACTIONS_1D, 1).unwrap();
        let o = RefineOptions::new(threshold, min, 1 << 20).unwrap();
        let r = refine(&g, &t, &data, &o).unwrap();
        let before = cell_counts(&g, &data).unwrap();
        let after = cell_counts(&r.grid, &data).unwrap();
        let cells_before: Vec<usize> = g.shape().iter().map(|s| s - 1).collect();
        let cells_after: Vec<usize> = r.grid.shape().iter().map(|s| s - 1).collect();
        let strides_before = strides_of(&cells_before);
        let strides_after = strides_of(&cells_after);
        for (flat, &count) in after.iter().enumerate() {
            let mut parent = 0;
            for k in 0..n {
                let i = (flat / strides_after[k]) % cells_after[k];
                let a = &r.grid.axes()[k];
                parent += interval(&g.axes()[k], 0.5 * (a[i] + a[i + 1])) * strides_before[k];
            }
            prop_assert!(count >= o.min_experiences || before[parent] < o.min_experiences,
                "cell {} holds {} < {} but its parent held {}", flat, count, min, before[parent]);
        }
        prop_assert_eq!(after.iter().sum::<usize>(), 300);
    }

    #[test]
    fn cell_of_a_point_is_the_cell_eq2_uses(axes in prop::collection::vec(arb_axis(), 1..4), x in prop::collection::vec(-2.0f64..9.0, 3)) {
        let g = Grid::from_points(axes).unwrap();
        let n = g.ndim();
        let (idx, w) = g.weights(&x[..n]);
        let counts = cell_counts(&g, &x[..n]).unwrap();
        let cell = counts.iter().position(|&c| c == 1).unwrap();
        // The cell's lowest corner must carry a contribution value of the point, unless
        // the point sits on that corner's upper faces (then the weights vanish there).
        let cells: Vec<usize> = g.shape().iter().map(|s| s - 1).collect();
        let cs = strides_of(&cells);
        let vs = strides_of(&g.shape());
        let lowest: usize = (0..n).map(|k| ((cell / cs[k]) % cells[k]) * vs[k]).sum();
        let corners: Vec<usize> = product(&vec![vec![0, 1]; n]).iter()
            .map(|c| lowest + c.iter().zip(&vs).map(|(b, s)| b * s).sum::<usize>())
            .collect();
        for (&i, &wi) in idx.iter().zip(&w) {
            if wi > 0.0 {
                prop_assert!(corners.contains(&i));
            }
        }
    }
}
