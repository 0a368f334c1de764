use super::*;
use crate::learning::continuous::ContinuousQ;
use crate::learning::grid::Grid;
use crate::learning::tabular::TabularQ;
use proptest::prelude::*;

fn rng(seed: u64) -> Pcg64 {
    Pcg64 {
        state: (seed as u128) << 64 | 0x9e37_79b9,
        inc: ((seed as u128) << 1) | 1,
        has_uint32: false,
        uinteger: 0,
    }
}

fn learner(discrete: bool, tabular: bool) -> Box<dyn Learner> {
    let s = Grid::uniform(&[0.0, 0.0], &[1.0, 1.0], &[4, 3]).unwrap();
    let a = if discrete {
        Grid::discrete(3).unwrap()
    } else {
        Grid::uniform(&[-1.0], &[1.0], &[3]).unwrap()
    };
    if tabular {
        Box::new(TabularQ::new(s, a, 0.3, 0.8).unwrap())
    } else {
        Box::new(ContinuousQ::new(s, a, 0.3, 0.8).unwrap())
    }
}

/// One frame as an env gives it: the observation, the reward, and how it ends (0 terminated,
/// 1 truncated, else not), with the observation a reset would give after an end.
#[derive(Debug, Clone)]
struct Frame {
    x: [f64; 2],
    r: f64,
    end: u8,
    reset: [f64; 2],
}

fn frames() -> impl Strategy<Value = Vec<Frame>> {
    let coord = -0.2f64..1.2;
    let frame = (
        (coord.clone(), coord.clone()),
        -1.0f64..1.0,
        0u8..12,
        (coord.clone(), coord),
    )
        .prop_map(|((a, b), r, end, (c, d))| Frame {
            x: [a, b],
            r,
            end,
            reset: [c, d],
        });
    prop::collection::vec(frame, 1..120)
}

/// Drives `lp` as `Agent.learn` drives it (start, then one step per frame, start again after an
/// end); returns the action of every frame and the observation it was chosen at, and last the
/// action chosen for the frame after the frames when the budget was not spent.
fn drive(
    lp: &mut OnlineLoop,
    l: &mut dyn Learner,
    mut mem: Option<&mut Memory>,
    x_start: [f64; 2],
    fs: &[Frame],
) -> Vec<(Vec<f64>, [f64; 2])> {
    let mut taken = Vec::new();
    let mut obs = x_start;
    let mut action = lp.start(l, &obs).unwrap().map(|a| a.to_vec());
    for f in fs {
        let Some(a) = action.take() else { break };
        taken.push((a, obs));
        let (term, trunc) = (f.end == 0, f.end == 1);
        action = lp
            .step(l, mem.as_deref_mut(), &f.x, f.r, term, trunc)
            .unwrap()
            .map(|a| a.to_vec());
        obs = f.x;
        if term || trunc {
            obs = f.reset;
            action = lp.start(l, &obs).unwrap().map(|a| a.to_vec());
        }
    }
    taken.extend(action.map(|a| (a, obs)));
    taken
}

/// The literal loop of `Agent.learn` in Python (a `Segmenter` per env, `_explore` at an
/// interval's opening, `online.learn` at each time to update), fed the frames and the loop's
/// actions: checks each action against what that loop would have chosen, and returns the
/// learner, the memory, the generator and the updates it ends with.
#[allow(clippy::too_many_arguments)]
fn reference(
    mut l: Box<dyn Learner>,
    mut mem: Option<Memory>,
    mut g: Pcg64,
    mut timing: Option<TimingRule>,
    schedule: Schedule,
    replays: usize,
    start: u64,
    fs: &[Frame],
    taken: &[(Vec<f64>, [f64; 2])],
) -> (Box<dyn Learner>, Option<Memory>, Pcg64, u64) {
    let (mut open, mut new_episode, mut updates) = (false, true, 0);
    let (mut x0, mut u, mut r) = (vec![], vec![], 0.0);
    let mut s = l.scratch();
    for (k, (a, obs)) in taken.iter().enumerate() {
        if open {
            assert_eq!(a, &u, "frame {k}: the held action");
        } else {
            let eps = schedule.at(start + k as u64);
            let random = eps >= 1.0 || (eps > 0.0 && g.next_double() < eps);
            let mut want = vec![0.0; a.len()];
            if !random {
                l.greedy_action_with(&mut s, obs, &mut want);
            } else if l.table().action_grid().is_discrete() {
                want[0] = g.below(3) as f64;
            } else {
                want[0] = g.uniform(-1.0, 1.0);
            }
            assert_eq!(a, &want, "frame {k}: the action chosen (eps {eps})");
            (x0, u, r, open) = (obs.to_vec(), a.clone(), 0.0, true);
            if new_episode {
                if let Some(t) = timing.as_mut() {
                    t.reset(l.table().state_grid(), obs);
                }
                new_episode = false;
            }
        }
        let Some(f) = fs.get(k) else { break };
        r += f.r;
        let end = f.end <= 1;
        let fire = match timing.as_mut() {
            Some(t) => t.step(l.table().state_grid(), &f.x, end).is_some(),
            None => true,
        };
        if fire {
            let t = Transition::new(&x0, &u, r, &f.x, f.end == 0);
            match mem.as_mut() {
                Some(m) => {
                    m.learn(l.as_mut(), &mut s, &t, replays);
                }
                None => {
                    l.update(&t).unwrap();
                }
            }
            updates += 1;
            open = false;
        }
        if end {
            (open, new_episode) = (false, true);
        }
    }
    (l, mem, g, updates)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The loop is the literal loop: the same actions, draws, updates and table, bit for bit,
    /// whatever the frames, the schedule, the timing, the memory and the kind of actions.
    #[test]
    fn the_loop_is_the_literal_loop(
        fs in frames(), start_x in (0.0f64..1.0, 0.0f64..1.0), seed in 0u64..1000,
        eps in (0.0f64..=1.0, 0.0f64..=1.0, 0.05f64..=1.0), budget in 1u64..150, done in 0u64..40,
        timed in any::<bool>(), memory in 0usize..3, discrete in any::<bool>(),
        tabular in any::<bool>(), timeout in 1usize..6,
    ) {
        let l0 = learner(discrete, tabular);
        let schedule = Schedule::new(eps.0, eps.1, eps.2, done + budget).unwrap();
        let timing = timed.then(|| TimingRule::new(timeout, 0.01, false).unwrap());
        let mem0 = (memory > 0).then(|| Memory::new(2, 1, 5 * memory, seed).unwrap());
        let replays = if memory > 0 { 3 } else { 0 };
        let mut lp =
            OnlineLoop::new(l0.as_ref(), timing.clone(), rng(seed), schedule, replays, done).unwrap();
        let (mut l, mut mem) = (learner(discrete, tabular), mem0.clone());
        let start = [start_x.0, start_x.1];
        let taken = drive(&mut lp, l.as_mut(), mem.as_mut(), start, &fs);
        let stepped = budget.min(fs.len() as u64);
        prop_assert_eq!(taken.len() as u64, budget.min(fs.len() as u64 + 1));
        prop_assert_eq!(lp.num_timesteps(), done + stepped);
        let (rl, rm, rg, updates) =
            reference(l0, mem0, rng(seed), timing, schedule, replays, done, &fs, &taken);
        prop_assert_eq!(l.table().q(), rl.table().q());
        prop_assert_eq!(mem, rm);
        prop_assert_eq!(lp.rng(), rg);
        prop_assert_eq!(lp.updates(), updates);
        // without the time to update every frame is an experience (eq. 9 once per frame)
        if !timed {
            prop_assert_eq!(updates, stepped);
        }
    }
}

#[test]
fn greedy_throughout_draws_nothing_and_random_throughout_draws_the_generators_stream() {
    let fs: Vec<Frame> = (0..50)
        .map(|k| Frame {
            x: [0.02 * k as f64, 0.5],
            r: 1.0,
            end: if k % 17 == 16 { 0 } else { 5 },
            reset: [0.1, 0.1],
        })
        .collect();
    let l0 = learner(false, false);
    let greedy = Schedule::new(0.0, 0.0, 1.0, 50).unwrap();
    let mut lp = OnlineLoop::new(l0.as_ref(), None, rng(3), greedy, 0, 0).unwrap();
    drive(
        &mut lp,
        learner(false, false).as_mut(),
        None,
        [0.5, 0.5],
        &fs,
    );
    assert_eq!(lp.rng(), rng(3));
    let random = Schedule::new(1.0, 1.0, 1.0, 50).unwrap();
    let mut lp = OnlineLoop::new(l0.as_ref(), None, rng(3), random, 0, 0).unwrap();
    let taken = drive(
        &mut lp,
        learner(false, false).as_mut(),
        None,
        [0.5, 0.5],
        &fs,
    );
    assert_eq!(taken.len(), 50);
    let mut g = rng(3);
    for (a, _) in &taken {
        assert_eq!(a[0], g.uniform(-1.0, 1.0));
    }
    assert_eq!(lp.rng(), g);
}

#[test]
fn bad_frames_are_rejected_and_change_nothing() {
    let mut l = learner(false, false);
    let schedule = Schedule::new(0.5, 0.1, 0.5, 10).unwrap();
    let timing = TimingRule::new(3, 0.01, false).ok();
    let mut lp = OnlineLoop::new(l.as_ref(), timing, rng(1), schedule, 0, 0).unwrap();
    let e = lp.step(l.as_mut(), None, &[0.5, 0.5], 1.0, false, false);
    assert_eq!(e.unwrap_err().arg, "step", "a step before start");
    lp.start(l.as_ref(), &[0.5, 0.5]).unwrap();
    let before = (lp.num_timesteps(), lp.rng(), l.table().q().to_vec());
    for (x, r, arg) in [
        (vec![f64::NAN, 0.5], 1.0, "observation"),
        (vec![0.5], 1.0, "observation"),
        (vec![0.5, 0.5], f64::INFINITY, "reward"),
    ] {
        let e = lp.step(l.as_mut(), None, &x, r, false, false).unwrap_err();
        assert_eq!(e.arg, arg);
    }
    assert_eq!(
        before,
        (lp.num_timesteps(), lp.rng(), l.table().q().to_vec())
    );
    assert_eq!(lp.start(l.as_ref(), &[1.0]).unwrap_err().arg, "observation");
    let e = Schedule::new(1.5, 0.0, 1.0, 10).unwrap_err();
    assert_eq!(e.arg, "exploration_initial_eps");
    assert_eq!(
        Schedule::new(1.0, 0.0, 0.0, 10).unwrap_err().arg,
        "exploration_fraction"
    );
    let over = OnlineLoop::new(l.as_ref(), None, rng(1), schedule, 0, 10).unwrap_err();
    assert_eq!(over.arg, "num_timesteps");
}
