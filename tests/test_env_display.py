"""cvq/BallChase-v0 and the display: "human" mode with and without an X server, and quiet
standard streams (pybullet's C-level chatter silenced)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

from chase import make, run
from cvq.envs import ENV_ID
from cvq.envs.ball_chase import BallChaseEnv


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_human_without_display_falls_back_with_a_clear_warning(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a display pybullet's GUI would print "cannot connect to X server" and exit the
    interpreter: a "human" env warns, saying why, and runs without a window instead (the
    process goes on, the physics and observations are those of any other env)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.warns(UserWarning, match="DISPLAY is not set.*without a window"):
        env = BallChaseEnv(render_mode="human")
    assert not env.sim.has_gui
    ref = make()
    a, b = run(env, 6, 10), run(ref, 6, 10)
    assert env.render() is None
    assert [x.tobytes() for x in a] == [y.tobytes() for y in b]
    env.close()
    env.close()
    ref.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_human_with_a_display_that_does_not_answer_falls_back() -> None:
    """A stale DISPLAY (a server that is gone) must not let pybullet exit the interpreter
    without a word: the env warns that the display does not answer and runs without a window.
    In a subprocess, since the failure this guards against ends the process."""
    script = """
import warnings, gymnasium as gym, cvq
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gym.make("cvq/BallChase-v0", render_mode="human")
assert not env.unwrapped.sim.has_gui
assert any("does not answer" in str(w.message) for w in caught), [str(w.message) for w in caught]
env.reset(seed=0)
env.step(env.action_space.sample())
env.close()
print("FELL BACK")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "DISPLAY": ":97"})
    assert "FELL BACK" in out.stdout, (out.returncode, out.stdout[-2000:], out.stderr[-2000:])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 check is Linux only")
def test_check_env_with_defaults_headless(monkeypatch: pytest.MonkeyPatch) -> None:
    """gymnasium's check_env with its default arguments on an env made through gym.make: it
    makes the env again in every render mode, "human" included, which falls back to a
    window-less client when there is no display."""
    monkeypatch.delenv("DISPLAY", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(ENV_ID).unwrapped)
    messages = [str(w.message) for w in caught]
    assert any("without a window" in m for m in messages), messages
    assert all("without a window" in m for m in messages), messages


_QUIET_SCRIPT = """
import gymnasium as gym, numpy as np
import cvq
env = gym.make("cvq/BallChase-v0")
env.reset(seed=0)
for _ in range(3):
    env.step(np.zeros(2, np.float32))
env.close()
for mode, kw in (("sync", {}), ("async", {"context": "fork"}), ("async", {"context": "spawn"})):
    envs = gym.make_vec("cvq/BallChase-v0", num_envs=2, vectorization_mode=mode,
                        vector_kwargs=kw, camera="analytic")
    envs.reset(seed=[1, 2])
    envs.step(np.zeros((2, 2), np.float32))
    envs.close()
"""


def test_quiet_fresh_interpreter() -> None:
    """A fresh interpreter that imports cvq, makes, resets and steps the env (and sync and
    async vector envs, forked and spawned workers) prints nothing at all: pybullet's C-level
    chatter ("pybullet build time", "argv[0]=") is silenced at the file-descriptor level."""
    out = subprocess.run([sys.executable, "-c", _QUIET_SCRIPT], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "PYTHONWARNINGS": "default"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout == "" and out.stderr == "", (out.stdout[-2000:], out.stderr[-2000:])


def test_quiet_keeps_python_output_and_restores_descriptors() -> None:
    """What Python prints around and inside the silenced block still arrives, in order, and
    the descriptors work afterwards, also when the block raises."""
    script = """
import os, sys
from cvq._pybullet import quiet, pybullet
print("before", flush=False)
try:
    with quiet():
        os.write(1, b"C-level chatter\\n")
        pybullet.connect(pybullet.DIRECT)
        raise KeyError("inside")
except KeyError:
    pass
print("after")
os.write(2, b"stderr works\\n")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "before\nafter\n" and out.stderr == "stderr works\n", out


_HUMAN_SCRIPT = """
import warnings
import gymnasium as gym, numpy as np, cvq
from gymnasium.utils.env_checker import check_env
env = gym.make("cvq/BallChase-v0", render_mode="human").unwrapped
assert env.sim.has_gui  # a display exists: the GUI opens
# with a spec, check_env also makes the other render modes (a second "human" env while this
# one holds the GUI) and closes an env twice
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(env)
bad = [str(w.message) for w in caught if "holds the pybullet GUI" not in str(w.message)]
assert not bad, bad
obs = env.reset(seed=4)[0]
for _ in range(5):
    obs = env.step(np.array([0.4, 0.6], np.float32))[0]
assert env.render() is None
env.close()
env.close()
ref = gym.make("cvq/BallChase-v0")
ref.reset(seed=4)
for _ in range(5):
    r = ref.step(np.array([0.4, 0.6], np.float32))[0]
assert r.tobytes() == obs.tobytes(), (r, obs)  # the GUI does not change the physics
print("HUMAN OK")
"""


@pytest.mark.slow  # a pybullet GUI under Xvfb
def test_human_mode_under_a_display() -> None:
    """check_env in "human" mode (pybullet GUI), in a subprocess: needs an X display, or
    xvfb-run to make one. About 10 s (the GUI's start-up and software OpenGL)."""
    cmd = [sys.executable, "-c", _HUMAN_SCRIPT]
    if not os.environ.get("DISPLAY"):
        if shutil.which("xvfb-run") is None:
            pytest.skip("no X display and no xvfb-run")
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 640x480x24"] + cmd
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert "HUMAN OK" in out.stdout, out.stdout[-2000:] + out.stderr[-3000:]
