"""cvq.Agent and cvq.data: grids from spaces, acting, online and offline learning, files."""
import copy
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium import spaces  # noqa: E402

import cvq  # noqa: E402
from cvq.agent import Agent  # noqa: E402
from cvq.data import Dataset, Segmenter, collect  # noqa: E402
from loops import bounded  # noqa: E402

from cvq.envs import GOAL, IMAGE_SIZE  # noqa: E402

OBS = spaces.Box(np.zeros(2, np.float32), np.array(IMAGE_SIZE, np.float32), dtype=np.float32)
ACT = spaces.Box(-1, 1, (2,), np.float32)


# -- construction ---------------------------------------------------------------------------
def test_grids_from_box_spaces():
    a = Agent(OBS, ACT, state_num=9, action_num=5, seed=0)
    assert a.state_grid.shape == (9, 9) and a.action_grid.shape == (5, 5)
    np.testing.assert_allclose(a.state_grid.low, [0, 0])
    np.testing.assert_allclose(a.state_grid.high, IMAGE_SIZE)
    assert a.q.shape == (81, 25)
    b = Agent(OBS, ACT, state_num=(3, 4), action_num=(2, 3), method="tabular")
    assert b.state_grid.shape == (3, 4) and b.action_grid.shape == (2, 3)
    assert isinstance(b.learner, cvq._core.TabularQ)
    assert isinstance(a.learner, cvq._core.ContinuousQ)


def test_unbounded_space_needs_bounds():
    env = gym.make("CartPole-v1")  # velocities are unbounded
    with pytest.raises(ValueError, match="unbounded"):
        Agent(env.observation_space, ACT)
    a = Agent(env.observation_space, ACT, state_num=3, observation_low=[-2.4, -3, -0.21, -3],
              observation_high=[2.4, 3, 0.21, 3])
    np.testing.assert_allclose(a.state_grid.high, [2.4, 3, 0.21, 3])
    env.close()


@pytest.mark.parametrize("kw, match", [
    ({"observation_space": spaces.Discrete(3)}, "Box"),
    ({"action_space": spaces.MultiDiscrete([3, 3])}, "Box .*or a Discrete"),
    ({"observation_space": spaces.Box(0, 1, (2, 2))}, "1-D"),
    ({"state_num": 1}, "points >= 2"),
    ({"state_num": (3, 3, 3)}, "one per axis"),
    ({"method": "dqn"}, "method"),
    ({"timeout": 0}, "timeout"),
    ({"hysteresis": -1.0}, "hysteresis"),
    ({"action_space": spaces.Discrete(3), "action_low": [0.0], "action_high": [2.0]}, "^action_low: .*Discrete"),
    ({"action_space": spaces.Discrete(3), "action_num": 3}, "^action_num: .*Discrete"),
    ({"interpolation": "cubic"}, "^interpolation: "),
    ({"observation_space": spaces.MultiBinary(2), "observation_low": [0, 0], "observation_high": [1, 1]}, "Box"),
])
def test_bad_arguments(kw, match):
    args = {"observation_space": OBS, "action_space": ACT, **kw}
    with pytest.raises(ValueError, match=match):
        Agent(**args)


def test_other_action_spaces_are_refused_saying_which_spaces_are_taken():
    with pytest.raises(ValueError) as e:
        Agent(OBS, spaces.MultiBinary(2))
    msg = str(e.value)
    assert msg.startswith("action:") and "Discrete" in msg and "1-D gymnasium Box" in msg
    assert "FlattenObservation" not in msg  # an observation wrapper is no help for actions


def test_agent_from_an_env_takes_its_spaces():
    env = gym.make("Pendulum-v1")
    a = Agent(env, state_num=5, action_num=3, seed=0)
    b = Agent(env.observation_space, env.action_space, state_num=5, action_num=3, seed=0)
    assert a.observation_space == env.observation_space and a.action_space == env.action_space
    assert a.state_grid == b.state_grid and a.action_grid == b.action_grid
    from gymnasium.vector import SyncVectorEnv
    venv = SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * 2)
    assert Agent(venv, state_num=5).observation_space == env.observation_space  # the single spaces
    venv.close()
    with pytest.raises(TypeError, match="not an env and an action_space"):
        Agent(env, env.action_space)
    env.close()


def test_timing_spec_is_checked_once_and_builds_the_agents_timing():
    spec = cvq.TimingSpec(timeout=np.int64(7), hysteresis=0.05)
    assert (spec.enabled, spec.timeout, spec.hysteresis, spec.same_vertex) == (True, 7, 0.05, False)
    assert type(spec.timeout) is int
    a, b = Agent(OBS, ACT, timing=spec), Agent(OBS, ACT, timeout=7, hysteresis=0.05)
    assert a.timing_spec == b.timing_spec == spec and (a.timeout, a.hysteresis, a.timing) == (7, 0.05, True)
    t = spec.update_timing(a.state_grid)
    assert isinstance(t, cvq.UpdateTiming) and (t.timeout, t.hysteresis) == (7, 0.05)
    assert cvq.TimingSpec(enabled=False).update_timing(a.state_grid) is None
    for kw, arg in (({"timeout": 0}, "timeout"), ({"hysteresis": float("nan")}, "hysteresis")):
        with pytest.raises(cvq.ArgumentError, match=arg):  # checked even when disabled
            cvq.TimingSpec(enabled=False, **kw)
    with pytest.raises(TypeError, match="enabled"):
        cvq.TimingSpec(enabled="yes")
    with pytest.raises(TypeError, match="beside a TimingSpec"):
        Agent(OBS, ACT, timing=spec, timeout=5)
    with pytest.raises(AttributeError):
        spec.timeout = 3  # frozen


def test_repr_reads_like_the_constructor():
    r = repr(Agent(OBS, ACT, state_num=(9, 7), seed=2, timing=False))
    assert r == ("Agent(method='cvq', state_num=[9, 7], action_num=[5, 5], alpha=0.2, gamma=0.9, seed=2, "
                 "timing=TimingSpec(enabled=False, timeout=30, hysteresis=0.01, same_vertex=False))")


def test_long_calls_are_quiet_by_default():
    import inspect
    from cvq import refinement
    defaults = {f.__qualname__: inspect.signature(f).parameters[p].default
                for f, p in ((collect, "progress"), (Agent.fit, "progress"), (Agent.refine, "progress"),
                             (refinement.refine, "progress"), (Agent.learn, "progress_bar"))}
    assert set(defaults.values()) == {False}, defaults
    assert inspect.signature(Agent.fit).parameters["max_sweeps"].default == 300
    assert inspect.signature(Agent.refine).parameters["max_sweeps"].default == 300


# -- acting -------------------------------------------------------------------------------
def test_act_greedy_and_random_in_box_and_seeded():
    a = Agent(OBS, ACT, seed=3)
    a.learner.q = np.random.default_rng(0).normal(size=a.q.shape)
    g = a.act([100.0, 50.0])
    assert g.shape == (2,) and g.dtype == np.float32
    np.testing.assert_allclose(g, a.learner.greedy_action(np.array([100.0, 50.0])), atol=1e-6)
    r1 = [a.act([100, 50], explore=True) for _ in range(5)]
    b = Agent(OBS, ACT, seed=3)
    r2 = [b.act([100, 50], explore=True) for _ in range(5)]
    np.testing.assert_array_equal(r1, r2)
    assert all(((x >= -1) & (x <= 1)).all() for x in r1)
    with pytest.raises(ValueError):
        a.act([1, 2], explore=2.0)


@pytest.mark.parametrize("low, high", [([-1.0], [1.0]), ([-2.0, 0.0], [2.0, 5.0]), ([0.0] * 3, [1.0, 2.0, 3.0])])
def test_random_actions_seeded_uniform_in_the_box(low, high):
    """Exploration is the agent's: one generator, seeded as gymnasium seeds an env's."""
    box = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
    a, b, c = Agent(OBS, box, seed=42), Agent(OBS, box, seed=42), Agent(OBS, box, seed=43)
    sa = [a._random_action() for _ in range(5)] + [a._random_action(7)]
    sb = [b._random_action() for _ in range(5)] + [b._random_action(7)]
    for x, y in zip(sa, sb):
        assert np.array_equal(x, y)
    assert not np.array_equal(c._random_action(7), Agent(OBS, box, seed=42)._random_action(7))
    one = sa[0]
    assert isinstance(one, np.ndarray) and one.shape == (len(low),) and one.dtype == np.float64
    many = a._random_action(1000)
    assert many.shape == (1000, len(low))
    lo, hi = np.array(low), np.array(high)
    assert np.all(many >= lo) and np.all(many <= hi)
    # roughly uniform: the mean is near the box centre
    np.testing.assert_allclose(many.mean(axis=0), (lo + hi) / 2, atol=0.15 * np.max(hi - lo))
    # the generator is gymnasium's: the same stream as an env seeded alike
    from gymnasium.utils import seeding
    rng, _ = seeding.np_random(42)
    np.testing.assert_array_equal(Agent(OBS, box, seed=42)._random_action(), rng.uniform(lo, hi))
    assert Agent(OBS, box)._random_action().shape == (len(low),)  # unseeded works too
    for bad, err in ((-1, ValueError), ("3", TypeError), (1.5, TypeError)):
        with pytest.raises(err, match="seed"):
            Agent(OBS, box, seed=bad)


def test_tabular_greedy_is_a_representative_action():
    a = Agent(OBS, ACT, method="tabular", seed=0)
    a.learner.q = np.random.default_rng(1).normal(size=a.q.shape)
    g = a.act([37.0, 181.0])
    assert any(np.allclose(g, v) for v in a.action_grid.vertices)


# -- online learning ------------------------------------------------------------------------
def _line(n, start=(20.0, 110.0), step=(2.0, 0.0)):
    return [np.array(start) + k * np.array(step) for k in range(n)]


def test_observe_holds_action_until_update_time():
    a = Agent(OBS, ACT, seed=0, timing=True, timeout=30)
    xs = _line(60)  # passes several vertices (32 px apart) left to right
    held = None
    updates = []
    for t in range(59):
        u = a.act(xs[t], explore=True)
        if held is None:
            held = u.copy()
        else:
            np.testing.assert_array_equal(u, held)
        td = a.observe(xs[t], u, 0.0, xs[t + 1], False, False)
        if td is not None:
            updates.append(t)
            held = None
    assert 1 <= len(updates) < 59, updates
    # zero rewards from a zero table: every target is 0, so the table stays 0 ...
    assert np.all(a.q == 0)
    # ... and the same pass with a reward moves the entries the held actions touched
    a.end_episode()
    for t in range(59):
        a.observe(xs[t], a.act(xs[t], explore=True), 1.0, xs[t + 1], False, False)
    assert a.q.max() > 0 and np.count_nonzero(a.q) < a.q.size


def test_observe_every_step_without_timing():
    a = Agent(OBS, ACT, seed=0, timing=False)
    xs = _line(10)
    tds = [a.observe(xs[t], a.act(xs[t], explore=True), 1.0, xs[t + 1], False) for t in range(9)]
    assert all(td is not None for td in tds)
    assert a.q.max() > 0


def test_observe_terminal_reward_reaches_q():
    a = Agent(OBS, ACT, seed=0, timing=True)
    x0, x1 = np.array([120.0, 100.0]), np.array(GOAL)
    td = a.observe(x0, np.array([0.5, 0.5]), 1.0, x1, True, False)
    assert td == pytest.approx(1.0)
    assert a.learner.q_value(x0, np.array([0.5, 0.5])) > 0
    # after an episode end the next interval starts afresh
    assert not a._segmenter.holding


def test_segmenter_sums_rewards_over_the_interval():
    grid = cvq._core.Grid([0, 0], [256, 220], [9, 9])
    seg = Segmenter(cvq._core.UpdateTiming(grid, timeout=5))
    x = np.array([40.0, 40.0])
    out = [seg.step(x, [0.1, 0.2], 0.5, x, False, False) for _ in range(5)]
    assert out[:4] == [None] * 4
    x0, u, r, x1, term = out[4]
    assert r == pytest.approx(2.5) and not term
    np.testing.assert_allclose(u, [0.1, 0.2])


# -- offline learning -----------------------------------------------------------------------
def _toy_data(n=400, seed=0):
    """1-D chain: moving right (u > 0) towards x = 1 is rewarded."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 1))
    u = rng.uniform(-1, 1, (n, 1))
    xn = np.clip(x + 0.2 * u, 0, 1)
    term = xn[:, 0] >= 0.95
    r = term.astype(float)
    return Dataset(x, u, r, xn, term, np.zeros(n, np.int64))


@pytest.mark.parametrize("method", ["cvq", "tabular"])
def test_fit_until_stable_learns_toy_chain(method):
    box = spaces.Box(0, 1, (1,), np.float32)
    act = spaces.Box(-1, 1, (1,), np.float32)
    a = Agent(box, act, state_num=6, action_num=3, method=method, seed=0)
    data = _toy_data()
    h = a.fit(data, max_sweeps=200, patience=3)
    # the same replay by hand: one core sweep at a time, counting the states whose best action
    # changed, stopping at the first run of 3 unchanged sweeps
    bare = cvq.Agent(box, act, state_num=6, action_num=3, method=method).learner
    td, changed, prev = [], [], np.asarray(bare.greedy_indices())
    for _ in bounded(200, "3 sweeps in a row without a change"):
        if len(changed) >= 3 and changed[-3:] == [0, 0, 0]:
            break
        td.append(float(bare.fit(*data.arrays(), epochs=1)[-1]))
        cur = np.asarray(bare.greedy_indices())
        changed.append(int((cur != prev).sum()))
        prev = cur
    assert h["converged"] and h["changed"] == changed and h["td"] == td and h["sweeps"] == len(changed) < 200
    np.testing.assert_array_equal(a.q, bare.q)
    for x in (0.1, 0.5, 0.8):
        assert a.act([x])[0] > 0  # go right


def test_fit_accepts_tuples_and_rejects_garbage():
    box = spaces.Box(0, 1, (1,), np.float32)
    a = Agent(box, box, state_num=3, action_num=3)
    a.fit(_toy_data(50).arrays(), max_sweeps=2)
    with pytest.raises(ValueError):
        a.fit("nonsense")


def test_agent_load_refuses_foreign_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a cvq agent"):
        Agent.load(bad)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="not a cvq agent"):
        Agent.load(tmp_path / "other.npz")


@pytest.mark.parametrize("what", ["agent", "dataset"])
def test_files_suffix_rule_folders_and_mode(tmp_path, what):
    import os
    obj = Agent(OBS, ACT, seed=1) if what == "agent" else _toy_data(20)
    cls = type(obj)
    for name in ("rl_model_1000_steps.zip", "x.pkl", "run.v2"):  # the name given is the file written
        assert obj.save(tmp_path / name) == tmp_path / name
        assert isinstance(cls.load(tmp_path / name), cls)
        (tmp_path / name).unlink()
    assert not list(tmp_path.iterdir())
    assert obj.save(tmp_path / "Upper.NPZ") == tmp_path / "Upper.NPZ"
    deep = obj.save(tmp_path / "no" / "dir" / "yet" / what)
    assert deep == tmp_path / "no" / "dir" / "yet" / f"{what}.npz"
    assert isinstance(cls.load(deep), cls)
    old = os.umask(0o027)
    try:
        p = obj.save(tmp_path / "shared.npz")
    finally:
        os.umask(old)
    assert (p.stat().st_mode & 0o777) == 0o640  # the umask's mode, as open() gives
    assert (obj.save(tmp_path / "plain.npz").stat().st_mode & 0o777) == 0o666 & ~old
    assert not [f for f in tmp_path.rglob(".*")]  # no temporary file left


# -- data -------------------------------------------------------------------------------------
def test_dataset_load_refuses_foreign_files(tmp_path):
    p = _toy_data(30).save(tmp_path / "d")
    (tmp_path / "junk.npz").write_bytes(b"\x00" * 10)
    with pytest.raises(ValueError, match="not a cvq data set"):
        Dataset.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="format tag"):
        Dataset.load(tmp_path / "foreign.npz")
    np.save(tmp_path / "arr.npy", np.zeros(3))
    with pytest.raises(ValueError):
        Dataset.load(tmp_path / "arr.npy")
    z = dict(np.load(p))
    z["version"] = np.array(99)
    np.savez(tmp_path / "future.npz", **z)
    with pytest.raises(ValueError, match="version 99"):
        Dataset.load(tmp_path / "future.npz")
    raw = p.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError):
        Dataset.load(tmp_path / "trunc.npz")
    with pytest.raises(ValueError, match="K = "):
        Dataset(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros(2), np.zeros((3, 2)), np.zeros(3), np.zeros(3))


def test_collect_is_seeded_and_holds_actions():
    env = gym.make("Pendulum-v1")
    a = Agent(env.observation_space, env.action_space, state_num=5, action_num=3)
    d1 = collect(env, 600, seed=5, state_grid=a.state_grid, timeout=10, progress=False)
    d2 = collect(env, 600, seed=5, state_grid=a.state_grid, timeout=10, progress=False)
    d3 = collect(env, 600, seed=6, state_grid=a.state_grid, timeout=10, progress=False)
    np.testing.assert_array_equal(d1.x, d2.x)
    np.testing.assert_array_equal(d1.u, d2.u)
    assert not np.array_equal(d1.u, d3.u)
    assert 600 / 10 <= len(d1) < 600  # held actions: fewer experiences than frames, timeout bounds it
    assert d1.meta["episodes_truncated"] == 3  # Pendulum's 200-frame limit
    spec = cvq.TimingSpec(timeout=10)
    d4 = collect(env, 600, seed=5, state_grid=a.state_grid, timing=spec)
    np.testing.assert_array_equal(d1.u, d4.u)  # the spec and the loose keywords are one timing
    assert d4.meta["timeout"] == 10 and d4.meta["timing"] is True
    every = collect(env, 300, seed=5, timing=False, progress=False)
    assert len(every) == 300
    with pytest.raises(ValueError):
        collect(env, 100, seed=0)  # timing needs a grid
    env.close()


# -- beyond BallChase: Pendulum-v1 ------------------------------------------------------------
def _pendulum_return(env, policy, seeds):
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        total = 0.0
        for _ in bounded(201, "a Pendulum episode's end"):  # truncated at 200 frames
            obs, r, term, trunc, _ = env.step(policy(obs))
            total += r
            if term or trunc:
                break
        out.append(total)
    return float(np.mean(out))


@pytest.mark.slow  # 60k frames, 300 sweeps; learning is tested on smaller tasks too
def test_agent_learns_pendulum_better_than_random():
    env = gym.make("Pendulum-v1")
    # 15 points on each of cos(theta), sin(theta), theta_dot; 3 torques (-2, 0, 2); the paper's
    # alpha 0.2 and gamma 0.9; offline replay of uniformly random transitions, every step an
    # experience (timing=False: Pendulum's state changes on every step).
    agent = Agent(env.observation_space, env.action_space, state_num=15, action_num=3,
                  method="cvq", gamma=0.9, timing=False, seed=0)
    data = collect(env, PENDULUM_FRAMES, seed=0, timing=False, progress=False)
    agent.fit(data, max_sweeps=PENDULUM_SWEEPS, patience=3)
    seeds = range(100, 110)
    rng = np.random.default_rng(0)
    random_return = _pendulum_return(env, lambda o: rng.uniform(-2, 2, (1,)).astype(np.float32), seeds)
    learned_return = _pendulum_return(env, agent.act, seeds)
    env.close()
    print(f"Pendulum-v1 mean return over 10 episodes: random {random_return:.0f}, cvq {learned_return:.0f}")
    assert learned_return > random_return + 300, (learned_return, random_return)


PENDULUM_FRAMES = 60_000
PENDULUM_SWEEPS = 300


# -- the one rollout ---------------------------------------------------------------------------
class _Counter(gym.Env):
    """x counts the frames; the episode terminates at x = 3 (and would go on if stepped)."""

    observation_space = spaces.Box(0.0, 10.0, (1,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0.0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        self.x += 1.0
        return np.array([self.x], np.float32), float(action[0]), self.x == 3.0, False, {"x": self.x}


@pytest.mark.parametrize("autoreset", [True, False])
def test_rollout_resets_only_when_asked_and_holds_actions_per_interval(autoreset):
    from cvq.rollout import SingleEnvLoop, rollout
    from cvq.timing import Segmenter

    loop = SingleEnvLoop(_Counter(), autoreset=autoreset)
    chosen = []

    def choose(rows):
        chosen.append(rows.copy())
        return np.full((len(rows), 1), 0.1 * len(chosen))

    steps = rollout(loop, loop.reset(0), choose, segmenters=[Segmenter(None)] if autoreset else None)
    got = [next(steps) for _ in range(5)]
    assert [s.final_obs[0, 0] for s in got] == [1, 2, 3, 1 if autoreset else 4, 2 if autoreset else 5]
    assert [bool(s.terminated[0]) for s in got] == [False, False, True, False, False]
    assert [c[0, 0] for c in chosen] == [0, 1, 2, 0 if autoreset else 3, 1 if autoreset else 4]
    if autoreset:  # every frame is one experience, with the action chosen for it
        assert [len(s.closed) for s in got] == [1] * 5
        assert [s.closed[0][1][1][0] for s in got] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
        assert got[2].closed[0][1][4] is True and got[2].closed[0][2] == "terminal"
    else:
        assert all(s.closed == [] for s in got)


# -- observe checks its arguments when called -------------------------------------------------
def _observed(steps: int = 3):
    a = Agent(OBS, ACT, seed=3, timing=True)
    a.learner.q = np.random.default_rng(4).normal(size=a.q.shape)
    xs = [np.array([20.0 + 2 * k, 110.0]) for k in range(12)]
    for k in range(steps):  # an update interval left open, its action held
        a.observe(xs[k], a.act(xs[k], explore=True), 0.5, xs[k + 1], False)
    return a, xs


@pytest.mark.parametrize("arg, call", [
    ("reward", lambda a, x0, x1, u: a.observe(x0, u, float("nan"), x1, False)),
    ("reward", lambda a, x0, x1, u: a.observe(x0, u, np.inf, x1, False)),
    ("reward", lambda a, x0, x1, u: a.observe(x0, u, [1.0, 2.0], x1, False)),
    ("action", lambda a, x0, x1, u: a.observe(x0, np.zeros(3), 0.0, x1, False)),
    ("action", lambda a, x0, x1, u: a.observe(x0, np.array([np.nan, 0.0]), 0.0, x1, False)),
    ("obs", lambda a, x0, x1, u: a.observe(np.zeros(3), u, 0.0, x1, False)),
    ("obs", lambda a, x0, x1, u: a.observe(np.array([np.nan, 1.0]), u, 0.0, x1, False)),
    ("next_obs", lambda a, x0, x1, u: a.observe(x0, u, 0.0, np.zeros((2, 2)), False)),
    ("next_obs", lambda a, x0, x1, u: a.observe(x0, u, 0.0, [1.0, np.inf], False)),
])
def test_observe_refuses_bad_arguments_at_once_and_loses_nothing(arg, call):
    a, xs = _observed()
    twin = copy.deepcopy(a)  # the same agent, never given the bad call
    held = a.act(xs[3], explore=True)
    with pytest.raises(cvq.ArgumentError, match=rf"^{arg}: ") as e:
        call(a, xs[3], xs[4], held)
    assert e.value.arg == arg
    np.testing.assert_array_equal(a.act(xs[3], explore=True), held)  # the held action is still the good one
    for k in range(3, 11):  # and it learns on exactly as the twin does
        ta = a.observe(xs[k], a.act(xs[k], explore=True), 1.0, xs[k + 1], k == 10)
        tb = twin.observe(xs[k], twin.act(xs[k], explore=True), 1.0, xs[k + 1], k == 10)
        assert ta == tb
    np.testing.assert_array_equal(a.q, twin.q)


@pytest.mark.parametrize("flatten", [False, True])
def test_image_observations_are_refused_once_with_the_way_out(flatten):
    """An image (or FlattenObservation's 168960 values) cannot be a grid's axes: say so, and
    name a feature extractor such as BallChase's centroid mode, not the grid's axis limit."""
    image = spaces.Box(0, 255, (220, 256, 3), np.uint8)
    space = spaces.flatten_space(image) if flatten else image
    with pytest.raises(ValueError) as e:
        Agent(space, ACT)
    msg = str(e.value)
    assert msg.startswith("observation: ") and "168960 values" in msg and "feature extractor" in msg
    assert "observation='centroid'" in msg and "FlattenObservation" not in msg and "axes; at most" not in msg
