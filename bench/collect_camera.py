"""Collection cost through the rendered camera against the analytic one (issue 16): the
pipeline's stage 1 (`collect_data`, as `cvq reproduce` runs it) with each camera, FRAMES frames
each, the cameras alternated twice; thread CPU time and wall time, collection frames/s, and the
ratio.

    python bench/collect_camera.py [FRAMES] [CAMERAS]

CAMERAS is a comma-separated subset of ``analytic,render`` (default both; ``analytic`` alone
times the main job's collection, e.g. to compare two versions of the library run with the same
command: the ratio of their frames/s is the speed-up).
"""
import os
import sys
import tempfile
import time

from cvq.paper.args import Args
from cvq.paper.experiment import Run, collect_data

FRAMES = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
CAMERAS = sys.argv[2].split(",") if len(sys.argv) > 2 else ["analytic", "render"]
if not set(CAMERAS) <= {"analytic", "render"}:
    raise SystemExit(f"CAMERAS must be a comma-separated subset of analytic,render, got {sys.argv[2]!r}")
print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
res = {}
for rep in range(2):
    for cam in CAMERAS:
        with tempfile.TemporaryDirectory() as out:
            run = Run.start(Args(collect_camera=cam, collect_frames=FRAMES, seed=rep, out=out,
                                 progress=False), quiet=True)
            t0, c0 = time.perf_counter(), time.thread_time()
            d = collect_data(run)
            w, c = time.perf_counter() - t0, time.thread_time() - c0
        res.setdefault(cam, []).append((w, c, len(d)))
        print(cam, rep, f"wall {w:.1f}s cpu {c:.1f}s experiences {len(d)}; {FRAMES / w:,.0f} frames/s "
              f"by wall, {FRAMES / c:,.0f} by CPU", flush=True)
best = {cam: [min(r[i] for r in rows) for i in (0, 1)] for cam, rows in res.items()}
for cam, (w, c) in best.items():
    print(f"{cam} collection (best of 2): {FRAMES / w:,.0f} frames/s by wall, {FRAMES / c:,.0f} by CPU; "
          f"400k frames: {w * 400000 / FRAMES:.0f}s wall")
if len(best) == 2:
    for k, i in (("wall", 0), ("cpu", 1)):
        print(f"{k}: render/analytic = {best['render'][i] / best['analytic'][i]:.2f}x")
