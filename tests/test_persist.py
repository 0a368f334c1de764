"""One file format for learners, agents and data sets (cvq.save / cvq.load, cvq.persist), and
files written by cvq 0.1.0 (tests/data/v1_*.npz, made by that release) still load."""
from pathlib import Path

import copy
import pickle

import numpy as np
import pytest
from gymnasium import spaces

import cvq
from cvq.agent import Agent
from cvq.data import Dataset
from cvq.envs import IMAGE_SIZE

DATA = Path(__file__).resolve().parent / "data"
OBS = spaces.Box(np.zeros(2, np.float32), np.array(IMAGE_SIZE, np.float32), dtype=np.float32)
ACT = spaces.Box(-1, 1, (2,), np.float32)


def _transitions():
    with np.load(DATA / "v1_transitions.npz") as z:
        return tuple(z[k] for k in ("x", "u", "r", "x_next", "terminal"))


def test_v1_learner_loads_and_matches_a_fresh_computation():
    old = cvq.load(DATA / "v1_learner.npz")
    assert type(old) is cvq.ContinuousQ and (old.alpha, old.gamma) == (0.3, 0.8)
    assert not old.action_grid.is_uniform and old.state_grid.is_uniform
    # cvq 0.1.0 learned these transitions; the same equations here give the same table, bit for bit
    fresh = cvq.ContinuousQ(old.state_grid, old.action_grid, alpha=0.3, gamma=0.8)
    fresh.update_batch(*_transitions())
    np.testing.assert_array_equal(old.q, fresh.q)
    np.testing.assert_array_equal(old.greedy_indices(), fresh.greedy_indices())


def test_v1_files_of_every_shape_load():
    x, u, r, xn, t = _transitions()
    # a TabularQ on a non-uniform state grid, saved without a suffix: found by its bare name
    tab = cvq.load(DATA / "v1_tabular")
    assert type(tab) is cvq.TabularQ and not tab.state_grid.is_uniform
    fresh = cvq.TabularQ(tab.state_grid, tab.action_grid, alpha=0.5, gamma=0.7)
    fresh.update_batch(x, u, r, xn, t)
    np.testing.assert_array_equal(tab.q, fresh.q)
    # a 1-D learner
    one = cvq.load(DATA / "v1_oned.npz", cvq.ContinuousQ)
    assert one.state_grid.shape == (5,) and one.action_grid.shape == (3,)
    fresh = cvq.ContinuousQ(one.state_grid, one.action_grid)
    fresh.update_batch(x[:, :1], u[:, :1], r, xn[:, :1], t)
    np.testing.assert_array_equal(one.q, fresh.q)
    # an unseeded cvq agent without timing, and an empty data set
    a = Agent.load(DATA / "v1_agent_cvq.npz")
    assert (a.method, a.seed, a.timing, a.state_num, a.action_num) == ("cvq", None, False, [5, 4], [3, 3])
    empty = Dataset.load(DATA / "v1_dataset_empty.npz")
    assert len(empty) == 0 and empty.x.shape == (0, 2)


def test_v1_agent_and_dataset_load():
    a = cvq.load(DATA / "v1_agent.npz")
    assert isinstance(a, Agent) and a.method == "tabular" and a.seed == 3
    assert (a.timeout, a.hysteresis, a.state_num, a.action_num) == (20, 0.02, [9, 9], [5, 5])
    assert a.history["sweeps"] == len(a.history["td"]) == 3
    b = Agent(OBS, ACT, method="tabular", seed=3)
    b.fit(_transitions(), max_sweeps=3)
    np.testing.assert_array_equal(a.q, b.q)
    assert Agent.load(DATA / "v1_agent.npz").method == "tabular"
    d = Dataset.load(DATA / "v1_dataset.npz")
    assert len(d) == 50 and d.meta == {"seed": 7, "note": "written by cvq 0.1.0"}
    np.testing.assert_array_equal(d.x, _transitions()[0][:50])


def _learner(cls, state_grid, action_grid):
    learner = cls(state_grid, action_grid, alpha=0.37, gamma=0.61)
    rng = np.random.default_rng(7)
    learner.q = rng.normal(size=learner.q.shape)
    return learner


def _agent(obs, act, **kw):
    agent = Agent(obs, act, seed=5, **kw)
    agent.learner.q = np.random.default_rng(2).normal(size=agent.q.shape)
    agent.act(np.asarray(agent.state_grid.low), explore=True)  # the generator moved on
    return agent


def _refined_agent():
    from test_refine import switch_task

    agent = Agent(spaces.Box(0.0, 1.0, (2,), np.float64), spaces.Box(-1.0, 1.0, (1,), np.float32),
                  state_num=5, action_num=3, seed=0)
    agent.refine(switch_task(2, k=1000), threshold=0.5, min_experiences=20)
    assert not agent.state_grid.is_uniform and agent.history["refine"]["rounds"]
    return agent


def _annealed_agent():
    from test_core_replay import data

    agent = Agent(spaces.Box(0.0, 1.0, (2,), np.float64), spaces.Box(-1.0, 1.0, (2,), np.float64),
                  state_num=6, action_num=3, seed=0, alpha=0.3, gamma=0.8)
    agent.fit(data(), max_sweeps=5)
    agent.anneal(data(), halvings=2, every=2, tail=2)
    return agent


POINTS = cvq.Grid.from_points([[0.0, 0.3, 1.0], [0.0, 0.5, 0.6, 1.0]])
SIMPLEX = cvq.Grid([0, 0], [1, 1], [4, 3], interpolation="simplex")
KINDS = {
    "ContinuousQ": lambda: _learner(cvq.ContinuousQ, cvq.Grid([0, 0], [1, 1], 3), cvq.Grid([-1], [1], 3)),
    "TabularQ, points": lambda: _learner(cvq.TabularQ, POINTS, cvq.Grid.from_points([[-1.0, 0.2, 1.0]])),
    "ContinuousQ, simplex": lambda: _learner(
        cvq.ContinuousQ, SIMPLEX, cvq.Grid([-1], [1], [3], interpolation="simplex")),
    "TabularQ, simplex, discrete actions": lambda: _learner(cvq.TabularQ, SIMPLEX, cvq.Grid.discrete(3)),
    "Agent": lambda: _agent(OBS, ACT),
    "Agent, tabular, no timing": lambda: _agent(OBS, ACT, method="tabular", timing=False),
    "Agent, Discrete, simplex": lambda: _agent(spaces.Box(0.0, 1.0, (1,), np.float32),
                                               spaces.Discrete(3, start=-1), state_num=9,
                                               interpolation="simplex"),
    "Agent, refined": _refined_agent,
    "Agent, annealed": _annealed_agent,
    "Dataset": lambda: Dataset(np.zeros((2, 2)), np.ones((2, 1)), [0, 1], np.zeros((2, 2)), [False, True],
                               [0, 0], {"seed": np.int64(3), "rate": np.float32(0.5)}),
}


def _same(got, want, where="state", dtype_of_got=False):
    """Equal, recursively; with ``dtype_of_got``, ``want`` is taken in ``got``'s dtype."""
    if isinstance(want, (dict, list, tuple)):
        assert type(got) is type(want) and len(got) == len(want), where
        keys = want.keys() if isinstance(want, dict) else range(len(want))
        for k in keys:
            _same(got[k], want[k], f"{where}[{k!r}]", dtype_of_got)
    else:
        got, want = np.asarray(got), np.asarray(want)
        if dtype_of_got:
            want = want.astype(got.dtype)
        assert got.dtype == want.dtype and np.array_equal(got, want), where


def _behaviour(obj, rng):
    """What the object does next: a learner's greedy actions and values, then its table after
    learning on the same batch; an agent's greedy and exploring actions; a data set's arrays."""
    g = obj.state_grid if not isinstance(obj, Dataset) else None
    if g is not None:
        x = rng.uniform(np.asarray(g.low) - 0.1, np.asarray(g.high) + 0.1, (20, g.ndim))
    if isinstance(obj, cvq.QLearner):
        out = [obj.greedy_action(x), obj.max_q(x)]
        u = np.asarray(obj.action_grid.vertices)[rng.integers(len(obj.action_grid), size=20)]
        obj.update_batch(x, u, rng.normal(size=20), x[::-1], rng.uniform(size=20) < 0.2)
        return out + [obj.q]
    if isinstance(obj, Agent):
        return [obj.predict(x)[0], obj.predict(x[3])[0], repr(obj)] + \
            [obj.act(x[k], explore=True) for k in range(5)]
    return [obj.arrays(), obj.meta]


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_round_trips_through_one_format(tmp_path, kind):
    """cvq.save then every way of loading gives the same object: its state field by field, and
    what it does next (a learner learns on, an agent's generator continues)."""
    obj = KINDS[kind]()
    path = cvq.save(obj, tmp_path / "obj")
    assert path == tmp_path / "obj.npz"
    with np.load(path) as z:
        assert str(z["format"]).startswith("cvq.") and int(z["version"]) == cvq.persist.VERSION
        assert str(z["cvq_version"]) == cvq.__version__
    cls = type(obj)
    loads = [lambda: cvq.load(path), lambda: cvq.load(str(path)), lambda: cvq.load(tmp_path / "obj"),
             lambda: cvq.load(path, cls)]
    if hasattr(cls, "load"):
        loads.append(lambda: cls.load(path))
    if isinstance(obj, Agent):
        loads.append(lambda: Agent.load(path, observation_space=obj.observation_space,
                                        action_space=obj.action_space))
    want_state = obj.__getstate__()
    for load in loads:
        back = load()
        assert type(back) is cls
        _same(back.__getstate__(), want_state)
    want = _behaviour(copy.deepcopy(obj), np.random.default_rng(0))
    for load in loads:
        back = load()
        # without its action space (not in the file) an agent acts in float32
        _same(_behaviour(back, np.random.default_rng(0)), want, kind,
              dtype_of_got=isinstance(back, Agent) and back.action_space is None)


def test_load_checks_the_class_and_save_the_object(tmp_path):
    cvq.save(cvq.TabularQ(cvq.Grid([0, 0], [1, 1], 3), cvq.Grid([-1], [1], 3)), tmp_path / "l")
    with pytest.raises(ValueError, match="holds a TabularQ; expected Agent"):
        cvq.load(tmp_path / "l.npz", Agent)
    with pytest.raises(TypeError, match="obj"):
        cvq.save(object(), tmp_path / "x")


def test_a_newer_file_says_which_version_wrote_it(tmp_path):
    path = cvq.save(cvq.ContinuousQ(cvq.Grid(0, 1, 2), cvq.Grid(0, 1, 2)), tmp_path / "l")
    z = dict(np.load(path))
    z["version"], z["cvq_version"] = np.array(7), np.array("9.1.0")
    np.savez(tmp_path / "new.npz", **z)
    with pytest.raises(ValueError, match=r"written by cvq 9\.1\.0 \(format version 7\)"):
        cvq.load(tmp_path / "new.npz")


class MyAgent(Agent):
    """A user's subclass: loading it gives it back."""


def test_subclasses_load_as_themselves(tmp_path):
    a = MyAgent(OBS, ACT, seed=1)
    p = a.save(tmp_path / "mine")
    assert type(MyAgent.load(p)) is MyAgent
    assert type(cvq.load(p)) is Agent  # without a class to expect, the registered one
    assert type(pickle.loads(pickle.dumps(a))) is MyAgent


def test_agent_pickle_and_copies_are_the_same_agent():
    box64 = spaces.Box(-1.0, 1.0, (2,), np.float64)
    a = Agent(OBS, box64, seed=np.int64(4), timing=True)
    a.learner.q = np.random.default_rng(0).normal(size=a.q.shape)
    xs = [np.array([20.0 + 2 * k, 110.0]) for k in range(8)]
    for k in range(3):  # an update interval left open, its action held
        a.observe(xs[k], a.act(xs[k], explore=True), 0.0, xs[k + 1], False)
    for b in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a), copy.copy(a)):
        assert type(b) is Agent and b.action_space == box64 and b.seed == 4
        np.testing.assert_array_equal(b.q, a.q)
        assert b.act(xs[3], explore=True).dtype == np.float64
        np.testing.assert_array_equal(b.act(xs[3], explore=True), a.act(xs[3], explore=True))
    # deep copies carry the time to update mid-interval: they go on identically
    c = copy.deepcopy(a)
    for k in range(3, 7):
        ta = a.observe(xs[k], a.act(xs[k], explore=True), 1.0, xs[k + 1], False)
        tc = c.observe(xs[k], c.act(xs[k], explore=True), 1.0, xs[k + 1], False)
        assert ta == tc
    np.testing.assert_array_equal(a.q, c.q)


def test_dataset_pickles_with_numpy_meta(tmp_path):
    d = Dataset(np.zeros((2, 2)), np.ones((2, 1)), [0, 1], np.zeros((2, 2)), [False, True], [0, 0],
                {"seed": np.int64(3), "rate": np.float32(0.5), "shape": np.array([2, 2])})
    for e in (pickle.loads(pickle.dumps(d)), cvq.load(cvq.save(d, tmp_path / "d"))):
        assert e.meta == {"seed": 3, "rate": 0.5, "shape": [2, 2]}
        np.testing.assert_array_equal(e.terminal, d.terminal)


def test_an_interrupted_save_leaves_the_old_file_whole(tmp_path, monkeypatch):
    learner = cvq.ContinuousQ(cvq.Grid(0, 1, 3), cvq.Grid(0, 1, 2))
    path = cvq.save(learner, tmp_path / "l")
    before = path.read_bytes()

    def broken(f, **_):
        f.write(b"half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(KeyboardInterrupt):
        cvq.save(learner, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["l.npz"]  # no temporary file left


def test_tags_and_versions_must_agree(tmp_path):
    path = cvq.save(Dataset(np.zeros((1, 2)), np.ones((1, 1)), [0], np.zeros((1, 2)), [False], [0]),
                    tmp_path / "d")
    z = dict(np.load(path))
    z["format"] = np.array("cvq-dataset")  # cvq 0.1's tag in a version-2 file
    np.savez(tmp_path / "mixed.npz", **z)
    with pytest.raises(ValueError, match="'cvq-dataset' and format version 2 do not go together"):
        cvq.load(tmp_path / "mixed.npz")


# -- damaged files: every failure to read is the library's ValueError -------------------------
def _small_objects():
    learner = cvq.ContinuousQ(cvq.Grid([0, 0], [1, 1], 3), cvq.Grid([-1], [1], 3))
    learner.q = np.random.default_rng(0).normal(size=learner.q.shape)
    agent = Agent(spaces.Box(0, 1, (2,), np.float32), spaces.Box(-1, 1, (1,), np.float32), state_num=3,
                  action_num=3, seed=2)
    agent.learner.q = np.random.default_rng(1).normal(size=agent.q.shape)
    data = Dataset(np.zeros((3, 2)), np.ones((3, 1)), [0, 1, 0], np.zeros((3, 2)), [False, True, False],
                   [0, 0, 1], {"seed": 3})
    return {"learner": learner, "agent": agent, "dataset": data}


def _same_state(a, b) -> bool:
    sa, sb = a.__getstate__(), b.__getstate__()
    return type(a) is type(b) and sa.keys() == sb.keys() and all(
        np.array_equal(np.asarray(sa[k]), np.asarray(sb[k])) for k in sa)


@pytest.mark.parametrize("flips", [250, pytest.param(2000, marks=pytest.mark.slow)])
@pytest.mark.parametrize("what", ["learner", "agent", "dataset"])
def test_flipped_bits_raise_the_librarys_error_or_load_the_same_object(tmp_path, what, flips):
    """A seeded sample of single-bit flips over the whole file: each load raises
    cvq.ArgumentError (a ValueError) naming the file with the cause chained, or gives back an
    object equal to the saved one (a flip in a field the reader ignores); nothing else."""
    obj = _small_objects()[what]
    raw = bytearray(cvq.save(obj, tmp_path / "orig").read_bytes())
    rng = np.random.default_rng(22)
    n = min(flips, 8 * len(raw))
    flips = rng.choice(8 * len(raw), size=n, replace=False)
    damaged = tmp_path / "damaged.npz"
    raised = same = 0
    for bit in flips:
        data = bytearray(raw)
        data[bit // 8] ^= 1 << (bit % 8)
        damaged.write_bytes(bytes(data))
        try:
            back = cvq.load(damaged)
        except cvq.ArgumentError as e:
            assert e.arg == "path" and str(damaged) in str(e), (bit, e)
            assert e.__cause__ is not None or "holds a" in str(e), (bit, e)
            raised += 1
            continue
        assert _same_state(back, obj), f"bit {bit}: a damaged file loaded as a different {what}"
        same += 1
    assert raised + same == n and raised > n // 2
