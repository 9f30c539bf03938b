"""Sweep throughput: serial vs 2 local pool workers vs 2 Dask LocalCluster workers.

Run: ``python benchmarks/sweep_benchmark.py [--points 8] [--duration 2.0] [--iterations 5]``.

Part 1 runs N points of a shortened paper experiment (a grid over the pd gain kp of joint 1,
so every point compiles its own law, as in a real sweep) with each executor, into fresh
output directories, and prints wall times and speed-ups (pool and cluster start-up
included). Part 2 measures the per-point overhead of each executor with trivially small
points (0.01 s trials, 1 iteration) after a warm-up sweep.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from ilc_cosim.sweep import parse_sweep, run_sweep

_OFFSET = {"warm": 0.5, "main": 0.0, "small": 0.25, "empty": 0.75}


def _spec(n: int, duration: float, iterations: int, tag: str):
    return parse_sweep({
        "base": "paper", "name": f"bench_{tag}", "seed": 1,
        "override": {"iterations": iterations, "trial": {"duration": duration}},
        "vary": [{"kind": "grid", "target": "law", "law": "pd", "param": "kp", "joint": 1,
                  "values": [400.0 + 10.0 * i + _OFFSET[tag] for i in range(n)]}],
    })


def _timed(spec, root: Path, executor: str, workers: int | None) -> float:
    out = root / f"{spec.name}_{executor}"
    t0 = time.perf_counter()
    res = run_sweep(spec, out_dir=out, executor=executor, workers=workers, quiet=True)
    dt = time.perf_counter() - t0
    assert res.complete and res.count("failed") == 0, res.missing
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--small-points", type=int, default=40)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        os.environ["ILC_COSIM_CACHE"] = str(root / "cache")  # fresh law compile cache
        # warm the FMU and compile caches so part 1 measures running, not building
        run_sweep(_spec(args.points, args.duration, 1, "warm"), out_dir=root / "warm",
                  executor="serial", quiet=True)
        spec = _spec(args.points, args.duration, args.iterations, "main")
        rows = [(name, _timed(spec, root, ex, w)) for name, ex, w in (
            ("serial", "serial", None), ("local pool, 2 workers", "local", 2),
            ("Dask LocalCluster, 2 workers", "dask", 2))]
        serial = rows[0][1]
        print(f"\n{args.points} points: paper experiment shortened to {args.duration:g} s, "
              f"{args.iterations} iterations, 2 laws")
        print(f"{'executor':32s} {'wall s':>8s} {'speed-up':>9s} {'s/point':>8s}")
        for name, t in rows:
            print(f"{name:32s} {t:8.2f} {serial / t:9.2f} {t / args.points:8.3f}")
        # per-point overhead with trivially small points
        n = args.small_points
        small = _spec(n, 0.01, 1, "small")
        run_sweep(small, out_dir=root / "small_warm", executor="serial", quiet=True)
        t_serial = _timed(small, root, "serial", None)
        t_pool = _timed(small, root, "local", 2)
        t_dask = _timed(small, root, "dask", 2)
        empty = _spec(1, 0.01, 1, "empty")
        run_sweep(empty, out_dir=root / "e_serial", executor="serial", quiet=True)
        t_pool1 = _timed(empty, root, "local", 2)
        t_dask1 = _timed(empty, root, "dask", 2)
        print(f"\n{n} trivially small points (0.01 s trial, 1 iteration), 2 workers")
        print(f"{'executor':32s} {'wall s':>8s} {'start-up s':>10s} {'ms/point':>9s}")
        for name, t, t1 in (("serial", t_serial, 0.0), ("local pool", t_pool, t_pool1),
                            ("Dask LocalCluster", t_dask, t_dask1)):
            print(f"{name:32s} {t:8.2f} {t1:10.2f} {1e3 * (t - t1) / max(n - 1, 1):9.1f}")
        per_pool = (t_pool - t_pool1) / (n - 1)
        per_dask = (t_dask - t_dask1) / (n - 1)
        print(f"\nDask vs local pool: start-up {t_dask1 - t_pool1:+.2f} s, per point "
              f"{1e3 * (per_dask - per_pool):+.1f} ms (wall, 2 workers)")


if __name__ == "__main__":
    main()
