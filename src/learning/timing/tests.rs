use super::*;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Toy grid: unit lattice on Z^n (eq. 3 with unit cells). Dominant vertex = rounded
/// coordinate on each axis (ties to the lower vertex), value = prod_k (1 - |x_k - round(x_k)|).
/// `width` is the number of vertices per axis for the flat index (C order, last axis fastest);
/// coordinates are expected in [0, width - 1].
struct Lattice {
    width: usize,
}

fn round_down_ties(x: f64) -> f64 {
    (x - 0.5).ceil()
}

impl Dominant for Lattice {
    fn dominant(&self, x: &[f64]) -> (usize, f64) {
        let mut idx = 0usize;
        let mut w = 1.0;
        for &xk in x {
            let r = round_down_ties(xk);
            idx = idx * self.width + r as usize;
            w *= 1.0 - (xk - r).abs();
        }
        (idx, w)
    }
}

const G: Lattice = Lattice { width: 10 };

fn timing(timeout: usize, h: f64, same: bool) -> TimingRule {
    TimingRule::new(timeout, h, same).unwrap()
}

/// Straight line from a to b in `frames` + 1 frames (row-major).
fn line(a: &[f64], b: &[f64], frames: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for t in 0..=frames {
        let s = t as f64 / frames as f64;
        for k in 0..a.len() {
            out.push(a[k] + s * (b[k] - a[k]));
        }
    }
    out
}

/// Seeded noise, uniform in [-amp, amp].
struct Noise(Xoshiro256PlusPlus);
impl Noise {
    fn next(&mut self, amp: f64) -> f64 {
        amp * (2.0 * self.0.random::<f64>() - 1.0)
    }
}

fn noise(seed: u64) -> Noise {
    Noise(Xoshiro256PlusPlus::seed_from_u64(seed))
}

fn rows(traj: &[f64], n: usize) -> Vec<&[f64]> {
    traj.chunks_exact(n).collect()
}

/// Frame with the largest contribution of vertex `v` over the trajectory (last one on ties).
fn closest_frame(traj: &[f64], n: usize, v: usize) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (t, x) in rows(traj, n).iter().enumerate() {
        let (dv, w) = G.dominant(x);
        if dv == v && w >= best.1 {
            best = (t, w);
        }
    }
    best.0
}

#[test]
fn new_validates() {
    assert_eq!(TimingRule::new(0, 0.01, false).unwrap_err().arg, "timeout");
    for h in [-0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(TimingRule::new(1, h, false).unwrap_err().arg, "hysteresis");
    }
    let t = TimingRule::new(1, 0.0, true).unwrap();
    assert_eq!(
        (t.timeout(), t.hysteresis(), t.same_vertex()),
        (1, 0.0, true)
    );
    assert!(TimingRule::new(0, 0.0, false)
        .unwrap_err()
        .to_string()
        .contains("timeout"));
    assert!(TimingRule::new(3, -1.0, false)
        .unwrap_err()
        .to_string()
        .starts_with("hysteresis: "));
}

/// The frame at which an online detector with hysteresis `h` must fire after the closest
/// frame `c` of vertex `v`: the first `t > c` with `w_v(c) - w_v(t) > h`.
fn expected_peak(traj: &[f64], n: usize, c: usize, h: f64) -> usize {
    let r = rows(traj, n);
    let m = G.dominant(r[c]).1;
    (c + 1..r.len())
        .find(|&t| m - G.dominant(r[t]).1 > h)
        .unwrap()
}

#[test]
fn straight_pass_1d_fires_once_near_closest_approach() {
    // many phases of the sampling relative to the vertex at x = 3; step ~ 0.031 per frame
    for k in 0..37 {
        let start = 2.2 + 0.001 * k as f64;
        let traj = line(&[start], &[3.45], 40);
        let c = closest_frame(&traj, 1, 3);
        // hysteresis 0: the very next frame
        let fires = timing(1000, 0.0, false).fire_times(&G, &traj, 1);
        assert_eq!(fires, vec![c + 1], "phase {k}");
        // hysteresis below the per-frame change: first frame whose fall exceeds it, <= c + 2
        let fires = timing(1000, 0.01, false).fire_times(&G, &traj, 1);
        assert_eq!(fires.len(), 1, "phase {k}: {fires:?}");
        assert_eq!(fires[0], expected_peak(&traj, 1, c, 0.01), "phase {k}");
        assert!(
            fires[0] > c && fires[0] <= c + 2,
            "phase {k}: fire {} closest {c}",
            fires[0]
        );
    }
}

#[test]
fn straight_pass_reverse_and_symmetric_sampling() {
    // moving down, sampled (nearly) symmetrically around the vertex: two frames tie
    let traj = line(&[3.6], &[2.55], 21); // step 0.05: frames near 3.025 and 2.975
    let c = closest_frame(&traj, 1, 3);
    let fires = timing(1000, 0.01, false).fire_times(&G, &traj, 1);
    assert_eq!(fires.len(), 1, "{fires:?}");
    assert!(
        fires[0] > c && fires[0] <= c + 2,
        "fire {fires:?} closest {c}"
    );
    assert_eq!(fires[0], expected_peak(&traj, 1, c, 0.01));
}

#[test]
fn straight_pass_2d_fires_once_near_closest_approach() {
    // vertex (4, 5): flat index 45; passes along x, diagonal, and along y
    for (a, b) in [
        ([3.3, 5.3], [4.45, 5.3]),
        ([3.3, 4.3], [4.4, 5.4]),
        ([4.3, 5.7], [4.3, 4.55]),
    ] {
        let traj = line(&a, &b, 50);
        let c = closest_frame(&traj, 2, 45);
        let fires = timing(1000, 0.0, false).fire_times(&G, &traj, 2);
        assert_eq!(fires, vec![c + 1], "{a:?}->{b:?}");
        let t = timing(1000, 0.005, false);
        let fires = t.fire_times(&G, &traj, 2);
        assert_eq!(fires.len(), 1, "{a:?}->{b:?}: {fires:?}");
        assert!(
            fires[0] > c && fires[0] <= c + 2,
            "{a:?}->{b:?}: fire {fires:?} closest {c}"
        );
        assert_eq!(fires[0], expected_peak(&traj, 2, c, 0.005));
        let mut u = t.clone();
        let r = rows(&traj, 2);
        u.reset(&G, r[0]);
        for (i, x) in r.iter().enumerate().skip(1) {
            let got = u.step(&G, x, false);
            if i == fires[0] {
                assert_eq!(got, Some(Reason::Peak));
                assert_eq!(u.last_reason(), Some(Reason::Peak));
                assert_eq!(u.anchor_vertex(), 45);
                assert_eq!(u.frames_since_update(), 0);
            } else {
                assert_eq!(got, None);
                assert_eq!(u.last_reason(), None);
            }
        }
    }
}

#[test]
fn pass_by_several_vertices_fires_once_each() {
    let traj = line(&[1.2], &[5.4], 84); // step 0.05, passes 2, 3, 4, 5
    let fires = timing(1000, 0.01, false).fire_times(&G, &traj, 1);
    assert_eq!(fires.len(), 4, "{fires:?}");
    for (f, v) in fires.iter().zip(2..) {
        let c = closest_frame(&traj, 1, v);
        assert!(*f > c && *f <= c + 2, "vertex {v}: fire {f} closest {c}");
    }
}

#[test]
fn standing_state_fires_at_timeout_exactly() {
    for x in [[3.0, 3.0], [3.2, 4.9], [0.5, 0.5]] {
        let traj: Vec<f64> = (0..100).flat_map(|_| x).collect();
        let t = timing(30, 0.01, true);
        assert_eq!(t.fire_times(&G, &traj, 2), vec![30, 60, 90], "{x:?}");
        let mut u = t.clone();
        u.reset(&G, &x);
        for i in 1..=30 {
            let r = u.step(&G, &x, false);
            if i < 30 {
                assert_eq!(r, None);
                assert_eq!(u.frames_since_update(), i);
            } else {
                assert_eq!(r, Some(Reason::Timeout));
                assert_eq!(u.last_reason(), Some(Reason::Timeout));
                assert_eq!(u.frames_since_update(), 0);
            }
        }
    }
    // timeout = 1 fires on every frame
    let traj = vec![2.0; 6];
    assert_eq!(
        timing(1, 0.0, false).fire_times(&G, &traj, 1),
        vec![1, 2, 3, 4, 5]
    );
}

#[test]
fn timeout_counts_from_the_last_update() {
    // pass vertex 3 (peak), then stand still: timeout 30 frames after the peak
    let mut traj = line(&[2.4], &[3.3], 18); // step 0.05
    let last = *traj.last().unwrap();
    traj.extend(std::iter::repeat_n(last, 70));
    let fires = timing(30, 0.01, false).fire_times(&G, &traj, 1);
    assert_eq!(fires.len(), 3, "{fires:?}");
    assert_eq!(fires[1], fires[0] + 30);
    assert_eq!(fires[2], fires[0] + 60);
}

#[test]
fn terminal_always_fires() {
    let mut t = timing(30, 0.01, false);
    t.reset(&G, &[3.0]);
    assert_eq!(t.step(&G, &[3.0], true), Some(Reason::Terminal));
    assert_eq!(t.last_reason(), Some(Reason::Terminal));
    assert_eq!(t.frames_since_update(), 0);
    assert_eq!(t.step(&G, &[3.0], true), Some(Reason::Terminal));
    // in the middle of a rise
    t.reset(&G, &[2.2]);
    assert_eq!(t.step(&G, &[2.7], false), None);
    assert_eq!(t.step(&G, &[2.8], true), Some(Reason::Terminal));
    // a terminal frame that is also a peak frame reports Terminal
    let mut t = timing(30, 0.01, false);
    t.reset(&G, &[2.4]);
    for x in [2.6, 2.8, 3.0] {
        assert_eq!(t.step(&G, &[x], false), None);
    }
    assert_eq!(t.step(&G, &[3.2], true), Some(Reason::Terminal));
    // ...and re-anchors: no peak follows for this dominance period
    assert_eq!(t.step(&G, &[3.4], false), None);
    // a terminal frame that is also a timeout frame reports Terminal
    let mut t = timing(2, 0.01, false);
    t.reset(&G, &[1.0]);
    assert_eq!(t.step(&G, &[1.0], false), None);
    assert_eq!(t.step(&G, &[1.0], true), Some(Reason::Terminal));
}

#[test]
fn step_before_reset_anchors() {
    let mut t = timing(3, 0.01, false);
    assert_eq!(t.step(&G, &[3.0], false), None);
    assert_eq!(t.frames_since_update(), 0);
    assert_eq!(t.dominant_vertex(), 3);
    assert_eq!(t.anchor_vertex(), 3);
    assert_eq!(t.step(&G, &[3.0], false), None);
    assert_eq!(t.step(&G, &[3.0], false), None);
    assert_eq!(t.step(&G, &[3.0], false), Some(Reason::Timeout));
    let mut t = timing(3, 0.01, false);
    assert_eq!(t.step(&G, &[3.0], true), Some(Reason::Terminal));
}

#[test]
fn hysteresis_suppresses_noise_at_a_dominance_boundary() {
    // standing on the boundary between vertices 2 and 3, with noise: dominance flips often
    let mut rng = noise(7);
    let traj: Vec<f64> = (0..400).map(|_| 2.5 + rng.next(0.004)).collect();
    let quiet = timing(10_000, 0.01, false).fire_times(&G, &traj, 1);
    assert!(quiet.is_empty(), "{quiet:?}");
    let noisy = timing(10_000, 0.0, false).fire_times(&G, &traj, 1);
    assert!(
        noisy.len() > 10,
        "hysteresis 0 should fire on noise: {noisy:?}"
    );
}

#[test]
fn hysteresis_suppresses_noise_standing_near_a_vertex() {
    // standing near the anchor vertex with noise; same_vertex = true so only hysteresis helps
    let mut rng = noise(11);
    let traj: Vec<f64> = (0..400)
        .flat_map(|_| [4.0 + rng.next(0.004), 6.0 + rng.next(0.004)])
        .collect();
    let quiet = timing(10_000, 0.01, true).fire_times(&G, &traj, 2);
    assert!(quiet.is_empty(), "{quiet:?}");
    let noisy = timing(10_000, 0.0, true).fire_times(&G, &traj, 2);
    assert_eq!(
        noisy.len(),
        1,
        "h = 0: one (false) peak per period: {noisy:?}"
    );
}

#[test]
fn hysteresis_gives_one_fire_on_a_noisy_pass() {
    let amp = 0.004;
    let h = 0.01;
    let step = 0.005;
    for seed in 1..20u64 {
        let mut rng = noise(seed);
        // from vertex 2's region (the reset's vertex) past vertex 3; x = 3 at frame 140
        let clean = line(&[2.3], &[3.45], 230);
        let traj: Vec<f64> = clean.iter().map(|x| x + rng.next(amp)).collect();
        let fires = timing(10_000, h, false).fire_times(&G, &traj, 1);
        assert_eq!(fires.len(), 1, "seed {seed}: {fires:?}");
        // after the closest approach, within the frames the value needs to fall by h + noise
        let lag = ((h + 2.0 * amp) / step).ceil() as usize + 1;
        assert!(
            fires[0] > 140 && fires[0] <= 140 + lag,
            "seed {seed}: {fires:?}"
        );
        // without hysteresis the noise on the way up fires early
        let early = timing(10_000, 0.0, false).fire_times(&G, &traj, 1);
        assert!(early[0] < 140 || early.len() > 1, "seed {seed}: {early:?}");
    }
}

#[test]
fn same_vertex_false_ignores_second_peak_at_last_update_vertex() {
    // pass 3 (peak at 3), graze the region of 4 without a peak there (0.502, then back
    // across the boundary: a fall of 0.005 from 0.502 happens in vertex 3's region), then
    // come back across 3 again
    let mut traj: Vec<f64> = (0..=220).map(|t| 2.4 + 0.005 * t as f64).collect(); // x=3 at 120
    traj.push(3.502);
    traj.extend((0..190).map(|t| 3.497 - 0.005 * t as f64)); // frame 222 + t
    let c2 = 222 + 99; // x = 3.002 at frame 321, closest to 3
    let h = 0.004;
    let once = timing(10_000, h, false).fire_times(&G, &traj, 1);
    assert_eq!(once.len(), 1, "{once:?}");
    assert!(once[0] > 120 && once[0] <= 122, "{once:?}");
    let twice = timing(10_000, h, true).fire_times(&G, &traj, 1);
    assert_eq!(twice.len(), 2, "{twice:?}");
    assert_eq!(twice[0], once[0]);
    assert_eq!(closest_frame(&traj[222..], 1, 3) + 222, c2);
    assert!(twice[1] > c2 && twice[1] <= c2 + 2, "{twice:?}");
    // a peak at a vertex other than the last update's fires normally with same_vertex=false:
    // here the region of 4 is entered fully, so 4 peaks, and then 3 is no longer the anchor
    let mut traj: Vec<f64> = (0..=260).map(|t| 2.4 + 0.005 * t as f64).collect(); // to 3.7
    traj.extend((1..250).map(|t| 3.7 - 0.005 * t as f64));
    let fires = timing(10_000, h, false).fire_times(&G, &traj, 1);
    assert_eq!(fires.len(), 3, "{fires:?}"); // 3, 4 (turning point), 3 again
}

#[test]
fn same_vertex_false_ignores_peak_after_timeout_at_that_vertex() {
    // a slow approach: the timeout fires while vertex 3 is dominant and rising, so the
    // following peak is at the last update's vertex
    let traj = line(&[2.6], &[3.4], 80); // step 0.01, x = 3 at frame 40
    let t = timing(30, 0.005, false);
    let fires = t.fire_times(&G, &traj, 1);
    assert_eq!(fires, vec![30, 60], "{fires:?}");
    let t = timing(30, 0.005, true);
    let fires = t.fire_times(&G, &traj, 1);
    assert_eq!(fires, vec![30, 41, 71], "{fires:?}");
}

#[test]
fn reset_is_an_update_moving_away_is_not_a_peak() {
    // start at vertex 3 and move away (still dominant): no peak even with same_vertex
    let traj = line(&[3.0], &[3.45], 45);
    assert!(timing(1000, 0.01, true).fire_times(&G, &traj, 1).is_empty());
    // rises by less than h after the reset then falls: no peak
    let mut t = timing(1000, 0.01, true);
    t.reset(&G, &[2.9]);
    for x in [2.904, 2.908, 2.9, 2.85, 2.8, 2.7, 2.6] {
        assert_eq!(t.step(&G, &[x], false), None, "x = {x}");
    }
    // rises by more than h after the reset then falls: a peak (same_vertex) at the max
    let mut t = timing(1000, 0.01, true);
    t.reset(&G, &[2.8]);
    for x in [2.85, 2.9, 2.95, 3.0] {
        assert_eq!(t.step(&G, &[x], false), None, "x = {x}");
    }
    assert_eq!(t.step(&G, &[3.05], false), Some(Reason::Peak));
    // ...but not with same_vertex = false: 3 was the reset's vertex
    let mut t = timing(1000, 0.01, false);
    t.reset(&G, &[2.8]);
    for x in [2.85, 2.9, 2.95, 3.0, 3.05, 3.1, 3.2, 3.3] {
        assert_eq!(t.step(&G, &[x], false), None, "x = {x}");
    }
}

#[test]
fn accessors_track_state() {
    let mut t = timing(100, 0.01, false);
    t.reset(&G, &[2.2, 7.1]);
    assert_eq!(t.dominant_vertex(), 27);
    assert_eq!(t.anchor_vertex(), 27);
    assert_eq!(t.frames_since_update(), 0);
    assert_eq!(t.last_reason(), None);
    assert_eq!(t.step(&G, &[2.6, 7.1], false), None);
    assert_eq!(t.dominant_vertex(), 37);
    assert_eq!(t.anchor_vertex(), 27);
    assert_eq!(t.frames_since_update(), 1);
    for x in [2.8, 3.0] {
        assert_eq!(t.step(&G, &[x, 7.1], false), None);
    }
    assert_eq!(t.step(&G, &[3.2, 7.1], false), Some(Reason::Peak));
    assert_eq!(t.anchor_vertex(), 37);
    assert_eq!(t.step(&G, &[3.3, 7.1], false), None);
    assert_eq!(t.last_reason(), None);
    assert_eq!(t.frames_since_update(), 1);
    // reset clears the reason and the counter
    t.reset(&G, &[5.0, 5.0]);
    assert_eq!(
        (
            t.frames_since_update(),
            t.last_reason(),
            t.dominant_vertex()
        ),
        (0, None, 55)
    );
    let u = t.clone();
    assert_eq!(format!("{u:?}"), format!("{t:?}"));
    assert_eq!(Reason::Peak.to_string(), "peak");
    assert_eq!(Reason::Timeout.as_str(), "timeout");
    assert_eq!(Reason::Terminal.as_str(), "terminal");
}

#[test]
fn fire_times_matches_step_loop_and_leaves_self_alone() {
    let mut rng = noise(3);
    let n = 2;
    let traj: Vec<f64> = {
        let mut x = [4.5, 4.5];
        let mut v = [0.0, 0.0];
        let mut out = Vec::new();
        for _ in 0..500 {
            for k in 0..n {
                v[k] = 0.9 * v[k] + rng.next(0.02);
                x[k] = (x[k] + v[k]).clamp(0.0, 9.0);
            }
            out.extend_from_slice(&x);
        }
        out
    };
    for (timeout, h, same) in [(30, 0.01, false), (7, 0.0, true), (1000, 0.05, false)] {
        let mut t = timing(timeout, h, same);
        t.reset(&G, &[1.0, 1.0]);
        t.step(&G, &[1.2, 1.0], false);
        let before = format!("{t:?}");
        let fires = t.fire_times(&G, &traj, n);
        assert_eq!(format!("{t:?}"), before);
        let mut u = timing(timeout, h, same);
        let r = rows(&traj, n);
        u.reset(&G, r[0]);
        let mut expect = Vec::new();
        let mut last = 0;
        for (i, x) in r.iter().enumerate().skip(1) {
            if let Some(reason) = u.step(&G, x, false) {
                assert_ne!(reason, Reason::Terminal);
                expect.push(i);
                assert!(i - last <= timeout);
                last = i;
            }
        }
        assert_eq!(fires, expect);
        if timeout < 1000 {
            assert!(!fires.is_empty());
        }
    }
}

#[test]
fn fire_times_edge_cases() {
    let t = timing(2, 0.01, false);
    assert!(t.fire_times(&G, &[], 1).is_empty());
    assert!(t.fire_times(&G, &[1.0], 1).is_empty());
    assert!(t.fire_times(&G, &[1.0, 2.0], 0).is_empty());
    // trailing partial row ignored
    assert_eq!(
        t.fire_times(&G, &[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], 2),
        vec![2]
    );
}

#[test]
fn grid_timing_checks_its_inputs() {
    let g = Grid::uniform(&[0.0, 0.0], &[8.0, 8.0], &[9, 9]).unwrap();
    assert_eq!(
        UpdateTiming::new(g.clone(), -1, 0.0, false)
            .unwrap_err()
            .arg,
        "timeout"
    );
    let mut t = UpdateTiming::new(g, 3, 0.01, false).unwrap();
    let bad = [
        t.reset(ArrayRef::new(&[1.0], &[1])),
        t.reset(ArrayRef::new(&[1.0, f64::NAN], &[2])),
        t.reset(ArrayRef::new(&[1.0, 2.0, 3.0, 4.0], &[2, 2])),
    ];
    assert!(bad.iter().all(|r| r.as_ref().unwrap_err().arg == "x"));
    t.reset(ArrayRef::new(&[3.0, 3.0], &[2])).unwrap();
    let frames: Vec<_> = (0..3)
        .map(|_| t.step(ArrayRef::new(&[3.0, 3.0], &[2]), false).unwrap())
        .collect();
    assert_eq!(frames, vec![None, None, Some(Reason::Timeout)]);
    let traj = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0];
    assert_eq!(
        t.fire_times(ArrayRef::new(&traj, &[4, 2])).unwrap(),
        vec![3]
    );
    let e = t.fire_times(ArrayRef::new(&traj, &[2, 4])).unwrap_err();
    assert_eq!(
        e.to_string(),
        "trajectory: expected shape (B, 2), got (2, 4)"
    );
    let e = t
        .fire_times(ArrayRef::new(&[3.0, f64::INFINITY], &[1, 2]))
        .unwrap_err();
    assert_eq!(e.arg, "trajectory");
}

#[test]
fn nan_state_does_not_panic() {
    struct NanGrid;
    impl Dominant for NanGrid {
        fn dominant(&self, _x: &[f64]) -> (usize, f64) {
            (0, f64::NAN)
        }
    }
    let mut t = timing(3, 0.01, true);
    t.reset(&NanGrid, &[0.0]);
    assert_eq!(t.step(&NanGrid, &[0.0], false), None);
    assert_eq!(t.step(&NanGrid, &[0.0], false), None);
    assert_eq!(t.step(&NanGrid, &[0.0], false), Some(Reason::Timeout));
}

#[test]
fn exported_state_restores_an_equal_rule_mid_interval() {
    // A pass by vertex 3 along a line: the copy goes on firing as the original does.
    let path = line(&[1.0], &[6.0], 40);
    let mut t = timing(25, 0.0, false);
    t.reset(&G, &path[..1]);
    for x in path[1..12].chunks(1) {
        t.step(&G, x, false);
    }
    assert!(
        t.frames_since_update() > 0,
        "the test wants an open interval"
    );
    let mut back = TimingRule::from_state(t.state()).unwrap();
    assert_eq!(back, t);
    for x in path[12..].chunks(1) {
        assert_eq!(back.step(&G, x, false), t.step(&G, x, false));
    }
    assert_eq!(back, t);
}

#[test]
fn damaged_state_is_refused_naming_the_field() {
    let mut t = timing(5, 0.0, false);
    t.reset(&G, &[3.0]);
    t.step(&G, &[3.0], false);
    let bad = |f: fn(&mut TimingState)| {
        let mut s = t.state();
        f(&mut s);
        TimingRule::from_state(s).unwrap_err().arg
    };
    assert_eq!(bad(|s| s.timeout = 0), "timeout");
    assert_eq!(bad(|s| s.hysteresis = f64::NAN), "hysteresis");
    assert_eq!(bad(|s| s.frames_since_update = 5), "frames_since_update");
    assert_eq!(bad(|s| s.started = false), "frames_since_update");
    assert_eq!(bad(|s| s.running_max = f64::INFINITY), "running_max");
    assert_eq!(bad(|s| s.anchor_value = f64::NAN), "anchor_value");
    let g = Grid::uniform(&[0.0], &[8.0], &[9]).unwrap();
    let mut s = t.state();
    s.anchor_vertex = 9;
    assert_eq!(
        UpdateTiming::from_state(g, s).unwrap_err().arg,
        "anchor_vertex"
    );
    assert_eq!(Reason::parse("reason", "late").unwrap_err().arg, "reason");
}
