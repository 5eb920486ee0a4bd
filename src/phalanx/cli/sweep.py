"""Parameter sweeps: ``phalanx sweep FILE.toml --grid KEY=V1,V2,... --seeds N``."""

from __future__ import annotations

import math
from pathlib import Path

from ..sweep import DEFAULT_SCATTER, GRID_KEYS

ORDER = 50


def register(sub) -> None:
    keys = ", ".join(f"{k} ({unit})" for k, (_, unit) in GRID_KEYS.items())
    p = sub.add_parser(
        "sweep", help="run a scenario over a grid of parameters and seeds, with metrics",
        description="Run a scenario at every point of a grid (the product of the --grid "
        "values), SEEDS times per point from scattered initial poses, and write one row of "
        "formation metrics per run (DIR/summary/runs.csv and runs.parquet), the mean per "
        "grid point (points.csv) and a heat map of --metric (heatmap.png, heatmap.svg). "
        "Finished runs are kept in DIR/runs/: running the same command again skips them. "
        f"Grid keys: {keys}.")
    p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a grid key and its values (repeat for more keys; gains and limits "
                   "apply to every robot, limits accept inf)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="repetitions per grid point, from scattered starts (default 1)")
    p.add_argument("--scatter", default=",".join(map(repr, DEFAULT_SCATTER)), metavar="R,H",
                   help="start of every robot: its virtual robot at t = 0 moved within R m "
                   "and turned within +-H rad (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="base seed: repetition s draws from SeedSequence([S, s]) (default 0)")
    p.add_argument("--metric", default="position_error_rms", metavar="NAME",
                   help="formation metric of the heat map (default %(default)s)")
    p.add_argument("--out", metavar="DIR", help="sweep folder (default out/sweep-<name>)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this Dask scheduler (extra [cluster]) instead of locally")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: all cores; 1: in this process)")
    p.add_argument("--engine", choices=("auto", "numpy", "numba"), default="auto",
                   help="zoh engine (default auto)")
    p.add_argument("--batch", type=int, metavar="B",
                   help="seeds per task, simulated together (default: up to 16)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from ..scenarios import load_scenario
    from ..sweep import Sweep, metric_names, metric_unit, parse_grid, parse_scatter, run_sweep

    grid = parse_grid(args.grid)
    scatter = parse_scatter(args.scatter)
    if args.metric not in metric_names():
        raise ValueError(f"--metric: unknown metric {args.metric!r}; choose one of "
                         f"{', '.join(metric_names())}")
    scenario = load_scenario(args.scenario)
    sweep = Sweep(scenario, grid, seeds=args.seeds, scatter=scatter, base_seed=args.seed,
                  engine=args.engine, batch=args.batch)
    out = Path(args.out) if args.out else Path("out") / f"sweep-{_safe(scenario.name)}"
    done = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers,
                     metric=args.metric, progress=None if not args.quiet else False)
    if args.quiet:
        return 0
    from ..sweep import point_means

    print(f"sweep {scenario.name}: {len(sweep.points)} grid points x {sweep.seeds} seeds = "
          f"{sweep.n_runs} runs ({done.ran} run now, {done.skipped} already done)")
    means = [m for m in point_means(done.rows, sweep.grid, args.metric) if math.isfinite(m[1])]
    if means:
        values, mean, std, n, _ = min(means, key=lambda m: m[1])
        where = ", ".join(f"{k}={v:g}" for k, v in values.items())
        unit = metric_unit(args.metric)
        print(f"lowest mean {args.metric}: {mean:.4g} {unit} (std {std:.2g}, {n} seeds) at "
              f"{where}")
    if done.parquet_note:
        print(done.parquet_note)
    print(f"wrote {out / 'summary'}")
    return 0


def _safe(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "scenario"
