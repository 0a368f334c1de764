//! The cost of a query in the core itself, multilinear against simplex state grids, for
//! n = 2 ... 8 axes of 4 vertices each and one action axis of 5, on a seeded random table:
//! the contribution values alone (eq. 2-3, or the simplex's n + 1), Q(x, u) (eq. 5), the
//! greedy action (eq. 6-7), max Q (eq. 8) and an update (eq. 9).
//!
//! `cargo run --release --example simplex_cost [rounds]` prints ns per query, the best of
//! `rounds` chunks for each kind, the kinds interleaved chunk by chunk, and the ratio
//! multilinear over simplex in the same run. A chunk lasts about `CHUNK_NS` (its length is
//! calibrated per n and op), well inside a scheduler time slice: on a loaded machine some
//! chunks of each kind then run without being preempted, and the best of them is the query's
//! own cost. A chunk of a fixed 2000 queries outlasts a slice once a query costs more than
//! about 2 us (multilinear updates from n = 6 on), so every such chunk also timed the other
//! processes' slices: that, not the core, was the 15x jump of the earlier bench from n = 5 to
//! n = 6. `simplex_cost QUERIES KIND N OP` runs one kind ("multilinear" or "simplex") at one n
//! for one op ("weights", "q", "greedy", "max_q", "update"), for callgrind.
use std::hint::black_box;
use std::time::Instant;

use cvq::learning::learner::Scratch;
use cvq::{ContinuousQ, Grid, Interpolation, Learner, Transition};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The wall time a chunk aims at (0.2 ms) and the most queries a chunk (and the data) holds.
const CHUNK_NS: f64 = 2e5;
const MAX_CHUNK: usize = 2000;
const OPS: [&str; 5] = ["weights", "q", "greedy", "max_q", "update"];

/// `b` random experiences in the unit box, the same for both kinds.
struct Data {
    n: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    r: Vec<f64>,
    x_next: Vec<f64>,
}

impl Data {
    fn new(n: usize, b: usize, seed: u64) -> Self {
        let mut g = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut draw = |k: usize| (0..k).map(|_| g.random::<f64>()).collect::<Vec<f64>>();
        Data {
            n,
            x: draw(b * n),
            u: draw(b),
            r: draw(b),
            x_next: draw(b * n),
        }
    }

    fn len(&self) -> usize {
        self.r.len()
    }
}

/// A learner on `n` axes of 4 vertices with the given interpolation and a seeded random
/// table (so that greedy actions differ between vertices, as after learning).
fn learner(n: usize, kind: Interpolation) -> ContinuousQ {
    let s = Grid::uniform(&vec![0.0; n], &vec![1.0; n], &vec![4; n])
        .unwrap()
        .with_interpolation(kind)
        .unwrap();
    let a = Grid::uniform(&[0.0], &[1.0], &[5]).unwrap();
    let mut l = ContinuousQ::new(s, a, 0.2, 0.9).unwrap();
    let mut g = Xoshiro256PlusPlus::seed_from_u64(n as u64);
    let q: Vec<f64> = (0..l.table().q().len())
        .map(|_| g.random::<f64>() * 2.0 - 1.0)
        .collect();
    l.table_mut().set_q(&q).unwrap();
    l
}

/// Runs `op` on queries `range` of `d`; returns something that depends on every result.
/// One loop per op, so that the loop itself costs next to nothing.
fn run(
    op: &str,
    l: &mut ContinuousQ,
    s: &mut Scratch,
    d: &Data,
    range: std::ops::Range<usize>,
) -> f64 {
    let n = d.n;
    let x = |k: usize| black_box(&d.x[k * n..(k + 1) * n]);
    let mut out = [0.0; 1];
    match op {
        "weights" => range
            .map(|k| {
                l.table()
                    .state_grid()
                    .weights_into(x(k), &mut s.xi, &mut s.xw);
                s.xw[0]
            })
            .sum(),
        "q" => range.map(|k| l.q_value_with(s, x(k), &d.u[k..k + 1])).sum(),
        "greedy" => range
            .map(|k| {
                l.greedy_action_with(s, x(k), &mut out);
                out[0]
            })
            .sum(),
        "max_q" => range.map(|k| l.max_q_with(s, x(k))).sum(),
        "update" => range
            .map(|k| {
                let xn = &d.x_next[k * n..(k + 1) * n];
                l.update_with(s, &Transition::new(x(k), &d.u[k..k + 1], d.r[k], xn, false))
            })
            .sum(),
        other => panic!("unknown op {other:?}; one of {OPS:?}"),
    }
}

/// Nanoseconds per query of chunk number `chunk`, `len` queries long.
fn chunk_ns(
    op: &str,
    l: &mut ContinuousQ,
    s: &mut Scratch,
    d: &Data,
    chunk: usize,
    len: usize,
) -> f64 {
    let start = (chunk * len) % (d.len() - len + 1);
    let t = Instant::now();
    black_box(run(op, l, s, d, start..start + len));
    t.elapsed().as_nanos() as f64 / len as f64
}

/// A chunk length that lasts about `CHUNK_NS` for the slower kind (multilinear), from the
/// best of a few short chunks.
fn chunk_len(op: &str, l: &mut ContinuousQ, s: &mut Scratch, d: &Data) -> usize {
    let ns = (0..5)
        .map(|c| chunk_ns(op, l, s, d, c, 16))
        .fold(f64::INFINITY, f64::min);
    ((CHUNK_NS / ns) as usize).clamp(16, MAX_CHUNK)
}

fn kind_of(name: &str) -> Interpolation {
    Interpolation::parse(name).expect("multilinear or simplex")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() >= 5 {
        let (b, n): (usize, usize) = (args[1].parse().unwrap(), args[3].parse().unwrap());
        let d = Data::new(n, b, 1);
        let mut l = learner(n, kind_of(&args[2]));
        let mut s = l.scratch();
        let t = Instant::now();
        black_box(run(&args[4], &mut l, &mut s, &d, 0..b));
        let ns = t.elapsed().as_nanos() as f64 / b as f64;
        println!("{} n = {n} {}: {ns:.1} ns per query", args[2], args[4]);
        return;
    }
    let rounds: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    println!(
        "ns per query (best of {rounds} chunks of about {} ms each), multilinear / simplex = ratio",
        CHUNK_NS / 1e6
    );
    print!("   n");
    for op in OPS {
        print!("  {op:>22}");
    }
    println!();
    for n in 2..=8 {
        let d = Data::new(n, 8 * MAX_CHUNK, 1);
        let mut ls = [
            learner(n, Interpolation::Multilinear),
            learner(n, Interpolation::Simplex),
        ];
        let mut ss = [ls[0].scratch(), ls[1].scratch()];
        print!("  {n:2}");
        for op in OPS {
            let len = chunk_len(op, &mut ls[0], &mut ss[0], &d);
            let mut best = [f64::INFINITY; 2];
            for round in 0..rounds {
                for k in 0..2 {
                    let ns = chunk_ns(op, &mut ls[k], &mut ss[k], &d, round, len);
                    best[k] = best[k].min(ns);
                }
            }
            print!(
                "  {:6.1} /{:6.1} = {:4.1}x",
                best[0],
                best[1],
                best[0] / best[1]
            );
        }
        println!();
    }
}
