"""Render benchmark (not a test): rasterisation frames/s and encoding cost per frame.

    python -m benchmarks.bench_render            # or: python benchmarks/bench_render.py

Rasterisation = one `Scene.frame` call (background copy, colour mapping, world->pixel,
disc splatting, box outline, label, float -> uint8), no encoding, for 1e4 and 1e5
particles at 640x480 with a particle radius of half the mean spacing of particles filling
the domain (as sphcli writes it). Encoding = appending already rasterised frames to a PNG
directory sink and to a GIF sink (including the GIF's close), per frame. Each figure is
the median of several repetitions. Targets: >= 100 frames/s at 1e4, >= 15 at 1e5.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
# numba reads its cache location at import time
os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1]
                                              / "build" / "numba_cache"))

from sphcli.render.scene import Scene, _Painter  # noqa: E402
from sphcli.render.writer import GifSink, PngDirSink  # noqa: E402

SIZE = (640, 480)
DOMAIN = (100.0, 75.0)


def _particles(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    pos = rng.uniform((0.0, 0.0), DOMAIN, size=(n, 2))
    spacing = np.sqrt(DOMAIN[0] * DOMAIN[1] / n)
    speed = rng.gamma(2.0, 1.0, size=n)
    return pos, speed, 0.5 * spacing


def _median_rate(fn, frames: int, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for k in range(frames):
            fn(k)
        times.append((time.perf_counter() - t0) / frames)
    return statistics.median(times)


def bench_raster(n: int, frames: int = 20, reps: int = 5) -> dict:
    pos, speed, radius = _particles(n)
    scene = Scene(size=SIZE, domain_size=DOMAIN, rectangles=np.array([[40.0, 0.0, 50.0, 20.0]]),
                  circles=np.array([[70.0, 50.0, 8.0]]), radius=radius,
                  value_range=(0.0, float(speed.max())), colorbar_title="speed")
    painter = _Painter("field", "speed", ["fluid"])

    def one(k):
        scene.frame(k, float(k), painter.layers(scene, [("fluid", pos, speed)]))

    one(0)  # compile / warm up
    per = _median_rate(one, frames, reps)
    return {"what": "rasterise", "particles": n, "size": f"{SIZE[0]}x{SIZE[1]}",
            "ms_per_frame": per * 1e3, "frames_per_s": 1.0 / per}


def bench_encode(fmt: str, frames: int = 20, reps: int = 3, n: int = 10_000) -> dict:
    pos, speed, radius = _particles(n)
    scene = Scene(size=SIZE, domain_size=DOMAIN, radius=radius,
                  value_range=(0.0, float(speed.max())), colorbar_title="speed")
    painter = _Painter("field", "speed", ["fluid"])
    rng = np.random.default_rng(1)
    imgs = []
    for k in range(frames):  # frames that differ (GIF merges identical ones)
        p = pos + rng.normal(scale=0.2, size=pos.shape)
        imgs.append(scene.frame(k, float(k), painter.layers(scene, [("fluid", p, speed)])))
    times = []
    for rep in range(reps):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            if fmt == "png":
                sink = PngDirSink(Path(tmp) / "frames")
            else:
                sink = GifSink(Path(tmp) / "a.gif", fps=20)
            for img in imgs:
                sink.append(img)
            sink.close()
            times.append((time.perf_counter() - t0) / frames)
    per = statistics.median(times)
    return {"what": f"encode {fmt}", "particles": n, "size": f"{SIZE[0]}x{SIZE[1]}",
            "ms_per_frame": per * 1e3, "frames_per_s": 1.0 / per}


def run_render_bench() -> list[dict]:
    """All figures as a list of rows (what, particles, size, ms_per_frame, frames_per_s)."""
    return [bench_raster(10_000), bench_raster(100_000, frames=10),
            bench_encode("png"), bench_encode("gif")]


def main() -> None:
    rows = run_render_bench()
    print(f"{'what':<12} {'particles':>10} {'size':>8} {'ms/frame':>10} {'frames/s':>10}")
    for r in rows:
        print(f"{r['what']:<12} {r['particles']:>10} {r['size']:>8} "
              f"{r['ms_per_frame']:>10.2f} {r['frames_per_s']:>10.1f}")


if __name__ == "__main__":
    main()
