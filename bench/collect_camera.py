"""Collection cost through the rendered camera against the analytic one (issue 16): the
pipeline's stage 1 (`collect_data`, as `cvq reproduce` runs it) with each camera, FRAMES frames
each, the two alternated twice; thread CPU time and wall time, and the ratio.

    python bench/collect_camera.py [FRAMES]
"""
import sys
import tempfile
import time

from cvq.paper.args import Args
from cvq.paper.experiment import Run, collect_data

FRAMES = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
res = {}
for rep in range(2):
    for cam in ("analytic", "render"):
        with tempfile.TemporaryDirectory() as out:
            run = Run.start(Args(collect_camera=cam, collect_frames=FRAMES, seed=rep, out=out,
                                 progress=False), quiet=True)
            t0, c0 = time.perf_counter(), time.thread_time()
            d = collect_data(run)
            w, c = time.perf_counter() - t0, time.thread_time() - c0
        res.setdefault(cam, []).append((w, c, len(d)))
        print(cam, rep, f"wall {w:.1f}s cpu {c:.1f}s experiences {len(d)}", flush=True)
for k, i in (("wall", 0), ("cpu", 1)):
    a = min(r[i] for r in res["analytic"])
    r_ = min(r[i] for r in res["render"])
    print(f"{k}: render/analytic = {r_ / a:.2f}x; 400k frames: analytic {a * 400000 / FRAMES:.0f}s, "
          f"render {r_ * 400000 / FRAMES:.0f}s")
