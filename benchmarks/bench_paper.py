"""Benchmark: the paper's run, end to end and in the library, against a naive baseline.

Run by hand (not part of the tests):

    python benchmarks/bench_paper.py [--repeat 5]

It measures, in the same run:

* ``phalanx run paper --no-plots`` as a whole command (start-up included), and the
  interpreter's own start-up (``python -c pass``) for reference;
* ``phalanx.simulate`` of the paper scenario in zoh and continuous mode;
* a naive baseline: the same zero-order-hold closed loop written as a per-robot pure-Python
  loop with the ``math`` module (what a first implementation would look like).

and prints medians with the ratio of each against the baseline.  Record the figures in
docs/performance.md with the machine they came from.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import phalanx


def naive_paper_loop(scenario) -> float:
    """The paper's zoh closed loop, robot by robot, in pure Python; returns the final error."""
    ref = scenario.reference()
    sim, g = scenario.simulation, scenario.controller
    n_steps = int(round(sim.t_end / sim.dt))
    robots = [(r.offset, list(r.start)) for r in scenario.robots]
    err = 0.0
    for k in range(n_steps + 1):
        t = k * sim.dt
        lead = ref.evaluate(t)
        xl, yl, thl, vl, wl = (float(a) for a in lead[:5])
        for (lx, ly), pose in robots:
            x, y, th = pose
            c, s = math.cos(thl), math.sin(thl)
            xf, yf = xl + c * lx - s * ly, yl + s * lx + c * ly
            qx, qy = vl - wl * ly, wl * lx
            vf, thf, wf = math.hypot(qx, qy), thl + math.atan2(qy, qx), wl
            dx, dy = xf - x, yf - y
            ex = math.cos(th) * dx + math.sin(th) * dy
            ey = -math.sin(th) * dx + math.cos(th) * dy
            eth = math.atan2(math.sin(thf - th), math.cos(thf - th))
            v = g.k_x * ex + vf * math.cos(eth)
            w = wf + vf * g.k_y * ey + g.k_theta * g.k_y * math.sin(eth)
            err = math.hypot(ex, ey)
            half = 0.5 * w * sim.dt
            chord = v * sim.dt * (math.sin(half) / half if half else 1.0)
            pose[:] = [x + chord * math.cos(th + half), y + chord * math.sin(th + half),
                       th + 2 * half]
    return err


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    scenario = phalanx.load_scenario("paper")
    phalanx.simulate(scenario)  # warm up imports and caches

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "paper")
        cmd = [sys.executable, "-m", "phalanx.cli", "run", "paper", "--no-plots", "--quiet",
               "--out", out]
        rows = [
            ("naive per-robot Python loop (baseline)", lambda: naive_paper_loop(scenario)),
            ("phalanx.simulate, zoh", lambda: phalanx.simulate(scenario)),
            ("phalanx.simulate, continuous",
             lambda: phalanx.simulate(scenario, mode="continuous")),
            ("`phalanx run paper --no-plots` (whole command)",
             lambda: subprocess.run(cmd, check=True)),
            ("`python -c pass` (interpreter start-up)",
             lambda: subprocess.run([sys.executable, "-c", "pass"], check=True)),
        ]
        results = [(name, median_time(fn, args.repeat)) for name, fn in rows]

    base = results[0][1]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or '?'}"
          f"; Python {platform.python_version()}, numpy {np.__version__}")
    print(f"median of {args.repeat} runs; ratio = baseline time / time (higher is faster)\n")
    print(f"| {'what':<48} | {'time (s)':>9} | {'ratio':>6} |")
    print(f"|{'-' * 50}|{'-' * 11}|{'-' * 8}|")
    for name, t in results:
        print(f"| {name:<48} | {t:9.3f} | {base / t:6.2f} |")


if __name__ == "__main__":
    main()
