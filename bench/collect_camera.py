"""Collection cost through the rendered camera against the analytic one (issue 16): the
collection env and settings, FRAMES frames each, alternated, thread CPU time and wall."""
import time, sys
from cvq.paper.args import Args
from cvq.paper.experiment import collection_env, make_agent
from cvq.data import collect
from cvq.paper.experiment import TASK_FLAGS
FRAMES = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
res = {}
for rep in range(2):
    for cam in ("analytic", "render"):
        args = Args(collect_camera=cam)
        env = collection_env(args)
        probe = make_agent(env, "cvq", args)
        t0, c0 = time.perf_counter(), time.thread_time()
        d = collect(env, FRAMES, seed=rep, state_grid=probe.state_grid, timing=probe.timing_spec,
                    explore=args.explore, action_grid=probe.action_grid, info_flags=TASK_FLAGS)
        w, c = time.perf_counter() - t0, time.thread_time() - c0
        env.close()
        res.setdefault(cam, []).append((w, c, len(d)))
        print(cam, rep, f"wall {w:.1f}s cpu {c:.1f}s experiences {len(d)}", flush=True)
for k in ("wall", "cpu"):
    i = 0 if k == "wall" else 1
    a = min(r[i] for r in res["analytic"]); r_ = min(r[i] for r in res["render"])
    print(f"{k}: render/analytic = {r_/a:.2f}x; 400k frames: analytic {a*400000/FRAMES:.0f}s, render {r_*400000/FRAMES:.0f}s")
