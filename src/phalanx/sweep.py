"""Parameter sweeps: a grid of gains, limits and time settings, times seeded repetitions.

A sweep runs a scenario at every point of a grid (the Cartesian product of the values given
per key) and, at each point, ``seeds`` times from scattered initial poses; every run is
summarised by the formation metrics of :func:`phalanx.metrics.compute_metrics`.

* **Grid keys** (:data:`GRID_KEYS`): the gains ``k_x``, ``k_y``, ``k_theta`` and the limits
  ``v_max``, ``omega_max`` (set for every robot, overriding per-robot values; ``inf`` lifts a
  limit), and the simulation's ``dt``, ``t_end`` and ``record_dt``.
* **Seeds**: repetition ``s`` starts every robot at its virtual robot at t = 0, moved
  uniformly within a disc of radius R (m) and turned uniformly within +-H (rad), drawn from
  ``numpy.random.default_rng(SeedSequence([base_seed, s]))``.  The run id ``pPPPP-sSSSS``
  (grid point, repetition) therefore fixes the draw, and repetition ``s`` starts from the
  same poses at every grid point (common random numbers: differences between grid points
  come from the parameters, not from the draws).
* **Tasks**: the seeds of a grid point run together as one batch
  (:func:`~phalanx.simulation.simulate_batch`), in blocks of ``batch`` consecutive seeds
  (fixed by the sweep, not by the number of workers, so that every way of running it gives
  the same numbers).  Tasks run locally in a :class:`concurrent.futures.ProcessPoolExecutor`
  on all cores (spawned workers, one numba thread each), in this process with
  ``workers=1``, or on a Dask cluster given its scheduler address (extra ``[cluster]``).
* **Resumable**: every finished run is written at once to ``DIR/runs/<run id>.json``; a sweep
  started again on the same folder skips the runs found there (raising ``seeds`` later adds
  runs; changing anything else is refused).  ``DIR/sweep.json`` records the settings.
* **Output**: ``DIR/summary/`` (written atomically at the end): ``runs.csv`` and
  ``runs.parquet`` (one row per run: run id, grid point, grid values, seed, engine, metrics;
  Parquet needs pyarrow), ``points.csv`` (per grid point: mean and standard deviation of
  the chosen metric over the seeds) and ``heatmap.png`` / ``heatmap.svg`` (see
  :func:`sweep_figure`).
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

__all__ = ["GRID_KEYS", "DEFAULT_SCATTER", "Sweep", "SweepOutcome", "metric_names",
           "metric_unit", "parse_grid", "parse_scatter", "point_means", "read_table",
           "run_sweep", "run_task", "scattered_starts", "sweep_figure"]

#: Grid keys: where they go and their unit.
GRID_KEYS = {
    "k_x": ("gain", "1/s"), "k_y": ("gain", "1/m^2"), "k_theta": ("gain", "m^2/s"),
    "v_max": ("limit", "m/s"), "omega_max": ("limit", "rad/s"),
    "dt": ("simulation", "s"), "t_end": ("simulation", "s"), "record_dt": ("simulation", "s"),
}
#: Default scatter of the initial poses: R = 0.1 m, H = 0.5 rad, about the initial errors of
#: the paper's followers (0.07 m and pi/6).
DEFAULT_SCATTER = (0.1, 0.5)
#: Recorded floats of one task are kept below this many bytes when choosing the batch size.
TASK_BYTES = 64 * 2**20
MAX_BATCH = 16


@functools.cache
def metric_names() -> tuple[str, ...]:
    """The per-run metric columns: the numeric formation metrics of
    :func:`~phalanx.metrics.compute_metrics` (imported on first use)."""
    from .metrics import FORMATION_METRICS, ROBOT_METRICS

    return tuple(k for k in ROBOT_METRICS + FORMATION_METRICS if k != "min_distance_pair")


def metric_unit(name: str) -> str:
    from .metrics import UNITS

    return UNITS.get(name, "")


# -- parsing -----------------------------------------------------------------------------

def parse_grid(specs) -> dict:
    """``["k_theta=1,3,10", "k_y=0.5,1"]`` -> ``{"k_theta": (1.0, 3.0, 10.0), ...}``.

    Raises ValueError (starting with ``--grid``) for a missing ``=``, an unknown or repeated
    key, a value that is not a number, a repeated value, or a value out of range (all > 0;
    limits may be ``inf``)."""
    if not specs:
        raise ValueError("--grid: give at least one KEY=V1,V2,... (keys: "
                         f"{', '.join(GRID_KEYS)})")
    grid = {}
    for spec in specs:
        key, sep, values = (part.strip() for part in str(spec).partition("="))
        if not sep or not key:
            raise ValueError(f"--grid: expected KEY=V1,V2,..., got {spec!r}")
        if key not in GRID_KEYS:
            raise ValueError(f"--grid: unknown key {key!r}; allowed: {', '.join(GRID_KEYS)}")
        if key in grid:
            raise ValueError(f"--grid: {key} is given twice")
        texts = [v.strip() for v in values.split(",")]
        if not values.strip() or any(not v for v in texts):
            raise ValueError(f"--grid {key}: expected comma-separated numbers, got {values!r}")
        nums = []
        for text in texts:
            try:
                v = float(text)
            except ValueError:
                raise ValueError(f"--grid {key}: expected a number, got {text!r}") from None
            limit = GRID_KEYS[key][0] == "limit"
            if math.isnan(v) or (math.isinf(v) and not (limit and v > 0)) or v <= 0:
                what = "> 0 or inf" if limit else "a finite number > 0"
                raise ValueError(f"--grid {key}: values must be {what} "
                                 f"({GRID_KEYS[key][1]}), got {text!r}")
            nums.append(v)
        if len(set(nums)) != len(nums):
            raise ValueError(f"--grid {key}: repeated value in {values!r}")
        grid[key] = tuple(nums)
    return grid


def parse_scatter(text) -> tuple[float, float]:
    """``"R,H"`` -> (R m, H rad), both finite and >= 0."""
    parts = str(text).split(",")
    try:
        r, h = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--scatter: expected R,H (m, rad), got {text!r}") from None
    if not (math.isfinite(r) and math.isfinite(h) and r >= 0 and h >= 0):
        raise ValueError(f"--scatter: R and H must be finite and >= 0, got {text!r}")
    return r, h


# -- the sweep ---------------------------------------------------------------------------

def _apply(scenario, values: dict):
    """The scenario with the grid values applied (gains and limits for every robot)."""
    from .scenarios import Limits

    gains = {k: v for k, v in values.items() if GRID_KEYS[k][0] == "gain"}
    limits = {k: v for k, v in values.items() if GRID_KEYS[k][0] == "limit"}
    sim = {k: v for k, v in values.items() if GRID_KEYS[k][0] == "simulation"}
    changes = {}
    if gains:
        changes["controller"] = replace(scenario.controller, **gains)
    if limits:
        changes["limits"] = replace(scenario.limits or Limits(), **limits)
    if gains or limits:
        robots = []
        for r in scenario.robots:
            g = replace(r.gains, **gains) if (gains and r.gains is not None) else r.gains
            lim = replace(r.limits, **limits) if (limits and r.limits is not None) \
                else r.limits
            robots.append(replace(r, gains=g, limits=lim))
        changes["robots"] = tuple(robots)
    out = scenario.replace(**changes) if changes else scenario
    if sim:
        out = out.with_simulation(**sim)
    return out


def _fingerprint(scenario) -> str:
    import hashlib

    text = scenario.text if scenario.text is not None else repr(scenario)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A sweep: the scenario, the grid, the repetitions and how they are drawn.

    scenario : the base :class:`~phalanx.scenarios.Scenario`.
    grid : ``{key: values}`` (see :func:`parse_grid`), in order: the first key varies slowest.
    seeds : repetitions per grid point (>= 1).
    scatter : (R m, H rad) of the initial poses (see the module docstring).
    base_seed : the seed of the whole sweep.
    engine : the zoh engine ("auto", "numpy" or "numba").
    batch : seeds per task; None chooses up to 16, fewer for big recordings.
    """

    scenario: object
    grid: dict
    seeds: int = 1
    scatter: tuple = DEFAULT_SCATTER
    base_seed: int = 0
    engine: str = "auto"
    batch: int | None = None
    points: tuple = field(init=False, repr=False)
    scenarios: tuple = field(init=False, repr=False)

    def __post_init__(self):
        from .scenarios import ScenarioError
        from .simulation.facade import ENGINES

        grid = parse_grid([f"{k}={','.join(map(repr, map(float, v)))}"
                           for k, v in dict(self.grid).items()])
        object.__setattr__(self, "grid", grid)
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"--seeds: expected an integer >= 1, got {self.seeds!r}")
        object.__setattr__(self, "scatter", parse_scatter(",".join(map(repr, self.scatter))))
        if isinstance(self.base_seed, bool) or not isinstance(self.base_seed, int) \
                or self.base_seed < 0:
            raise ValueError(f"--seed: expected an integer >= 0, got {self.base_seed!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"--engine: must be one of {', '.join(ENGINES)}, got "
                             f"{self.engine!r}")
        points = tuple(dict(zip(grid, combo, strict=True))
                       for combo in itertools.product(*grid.values()))
        scenarios = []
        for values in points:
            try:
                scenarios.append(_apply(self.scenario, values))
            except ScenarioError as err:
                where = ", ".join(f"{k}={v:g}" for k, v in values.items())
                raise ValueError(f"--grid: at {where}: {err}") from None
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "scenarios", tuple(scenarios))
        if self.batch is None:
            object.__setattr__(self, "batch", self._default_batch())
        elif isinstance(self.batch, bool) or not isinstance(self.batch, int) or self.batch < 1:
            raise ValueError(f"--batch: expected an integer >= 1, got {self.batch!r}")

    def _default_batch(self) -> int:
        from .results import FIELDS

        rows = max(int(s.simulation.t_end / s.simulation.record_dt) + 2 for s in self.scenarios)
        per_run = len(FIELDS) * rows * self.scenario.n_robots * 8
        return int(max(1, min(MAX_BATCH, TASK_BYTES // per_run)))

    # -- runs ------------------------------------------------------------------------------
    @property
    def n_runs(self) -> int:
        return len(self.points) * self.seeds

    def run_id(self, point: int, seed: int) -> str:
        return f"p{point:04d}-s{seed:04d}"

    def run_ids(self) -> list[str]:
        return [self.run_id(p, s) for p in range(len(self.points)) for s in range(self.seeds)]

    def blocks(self) -> list[tuple[int, tuple[int, ...]]]:
        """The tasks: (grid point, consecutive seeds), ``batch`` seeds at most."""
        return [(p, tuple(range(s0, min(s0 + self.batch, self.seeds))))
                for p in range(len(self.points)) for s0 in range(0, self.seeds, self.batch)]

    def task(self, point: int, seeds) -> dict:
        """The picklable description of one task, for :func:`run_task`."""
        return {"scenario": self.scenarios[point], "point": point, "values": self.points[point],
                "seeds": tuple(seeds), "ids": tuple(self.run_id(point, s) for s in seeds),
                "scatter": self.scatter, "base_seed": self.base_seed, "engine": self.engine}

    def identity(self) -> dict:
        """What a resumed sweep must share with the runs already in its folder."""
        return {"scenario": self.scenario.name, "fingerprint": _fingerprint(self.scenario),
                "grid": {k: list(v) for k, v in self.grid.items()},
                "scatter": list(self.scatter), "base_seed": self.base_seed,
                "engine": self.engine, "batch": self.batch}


def scattered_starts(scenario, seeds, scatter, base_seed) -> np.ndarray:
    """Initial poses (B, N, 3) of the repetitions ``seeds`` (see the module docstring)."""
    from .formations import scatter_poses
    from .simulation import initial_poses

    free = scenario.replace(robots=tuple(replace(r, start=None) for r in scenario.robots))
    x, y, th = initial_poses(free)
    out = []
    for s in seeds:
        rng_seed = np.random.SeedSequence([int(base_seed), int(s)])
        out.append(np.stack(scatter_poses(x, y, th, scatter[0], scatter[1], rng_seed),
                            axis=-1))
    return np.stack(out)


def _number(value):
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value


def run_task(task: dict) -> list[dict]:
    """Run one task (a grid point's block of seeds) and return one row per run."""
    from .metrics import compute_metrics
    from .simulation import simulate_batch

    scenario = task["scenario"]
    starts = scattered_starts(scenario, task["seeds"], task["scatter"], task["base_seed"])
    result = simulate_batch(scenario, starts=starts, engine=task["engine"])
    rows = []
    for b, (seed, run) in enumerate(zip(task["seeds"], task["ids"], strict=True)):
        one = replace(result, data={f: np.asarray(v[:, b]) for f, v in result.data.items()},
                      final={k: np.asarray(v[b]) for k, v in result.final.items()})
        formation = compute_metrics(one)["formation"]
        rows.append({"run": run, "point": task["point"], **task["values"], "seed": seed,
                     "engine": result.engine,
                     **{k: _number(formation.get(k)) for k in metric_names()}})
    return rows


# -- execution ---------------------------------------------------------------------------

def _worker_init():  # pragma: no cover - runs in the worker processes
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one process per core already


def _execute(tasks, scheduler, workers):
    """Yield the rows of each task as it finishes."""
    if scheduler is not None:
        yield from _execute_dask(tasks, scheduler)
        return
    if workers == 1 or len(tasks) == 1:
        for task in tasks:
            yield run_task(task)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init)
    try:
        futures = [pool.submit(run_task, t) for t in tasks]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _check_scheduler(address: str) -> str:
    if not re.fullmatch(r"tcp://[^\s:/]+:\d{1,5}", str(address)):
        raise ValueError(f"--scheduler: expected tcp://HOST:PORT, got {address!r}")
    return address


def _execute_dask(tasks, address):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler: needs dask.distributed; install it with "
                         "pip install 'phalanx[cluster]'") from None
    try:
        client = Client(_check_scheduler(address), timeout="10s")
    except OSError as err:
        raise OSError(f"--scheduler: cannot reach {address}: {err}") from None
    try:
        futures = [client.submit(run_task, t, pure=False) for t in tasks]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()


# -- the folder ----------------------------------------------------------------------------

def _write_json(path: Path, data) -> None:
    """Write a small JSON file atomically (temporary file, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _finished(runs_dir: Path, wanted: set) -> dict:
    rows = {}
    for path in runs_dir.glob("p*-s*.json"):
        if path.stem not in wanted:
            continue
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # unreadable: run it again
        if isinstance(row, dict) and row.get("run") == path.stem:
            rows[path.stem] = row
    return rows


def _open_folder(sweep: Sweep, out: Path) -> Path:
    manifest = out / "sweep.json"
    ident = sweep.identity()
    if manifest.is_file():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))["identity"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ValueError(f"--out: {manifest} is unreadable; remove the folder or choose "
                             "another --out") from None
        diff = sorted(k for k in set(ident) | set(old) if ident.get(k) != old.get(k))
        if diff:
            raise ValueError(f"--out: {out} holds a different sweep (differs in "
                             f"{', '.join(diff)}); choose another --out or remove it")
    elif out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"--out: {out} exists and is not a sweep folder (no sweep.json)")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    _write_json(manifest, {"identity": ident, "seeds": sweep.seeds,
                           "runs": sweep.n_runs, "points": len(sweep.points)})
    return out / "runs"


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: the table's rows, how many runs it ran and skipped, and
    the files it wrote."""

    rows: list
    ran: int
    skipped: int
    files: dict
    parquet_note: str | None = None


def run_sweep(sweep: Sweep, out, *, scheduler: str | None = None, workers: int | None = None,
              metric: str = "position_error_rms", progress: bool | None = None) -> SweepOutcome:
    """Run the sweep into folder ``out`` (resuming it) and write its summary.

    scheduler : ``tcp://HOST:PORT`` of a Dask scheduler; None runs locally.
    workers : local worker processes (default: all cores); 1 runs in this process.
    metric : the metric of the figure and of points.csv (one of :func:`metric_names`).
    progress : a tqdm bar of the runs on stderr; None shows it only on a terminal.
    """
    from tqdm.auto import tqdm

    if metric not in metric_names():
        raise ValueError(f"--metric: unknown metric {metric!r}; choose one of "
                         f"{', '.join(metric_names())}")
    if scheduler is not None:
        _check_scheduler(scheduler)
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers: expected an integer >= 1, got {workers!r}")
    out = Path(out)
    runs_dir = _open_folder(sweep, out)
    ids = sweep.run_ids()
    done = _finished(runs_dir, set(ids))
    skipped = len(done)
    tasks = [sweep.task(p, seeds) for p, seeds in sweep.blocks()
             if any(sweep.run_id(p, s) not in done for s in seeds)]
    bar = tqdm(total=len(ids), initial=skipped, unit="run", desc=f"sweep {sweep.scenario.name}",
               disable=(None if progress is None else not progress))
    ran = 0
    with bar:
        for rows in _execute(tasks, scheduler, workers):
            for row in rows:
                if row["run"] not in done:
                    _write_json(runs_dir / f"{row['run']}.json", row)
                    done[row["run"]] = row
                    ran += 1
                    bar.update(1)
    rows = [done[i] for i in ids]
    files, note = _write_summary(sweep, out, rows, metric)
    return SweepOutcome(rows=rows, ran=ran, skipped=skipped, files=files, parquet_note=note)


# -- table and figure ------------------------------------------------------------------------

def _columns(sweep: Sweep) -> list[str]:
    return ["run", "point", *sweep.grid, "seed", "engine", *metric_names()]


def _write_summary(sweep: Sweep, out: Path, rows: list, metric: str):
    from .rundir import atomic_directory

    cols = _columns(sweep)
    final = out / "summary"
    with atomic_directory(final) as tmp:
        _write_csv(tmp / "runs.csv", cols, rows)
        note = _write_parquet(tmp / "runs.parquet", cols, rows)
        means = point_means(rows, sweep.grid, metric)
        _write_csv(tmp / "points.csv", ["point", *sweep.grid, "seeds", f"{metric}_mean",
                                        f"{metric}_std", f"{metric}_undefined"],
                   [{"point": p, **v, "seeds": n, f"{metric}_mean": m,
                     f"{metric}_std": s, f"{metric}_undefined": u}
                    for p, (v, m, s, n, u) in enumerate(means)])
        fig = sweep_figure(rows, sweep.grid, metric, sweep.seeds)
        fig.savefig(tmp / "heatmap.png", dpi=150)
        fig.savefig(tmp / "heatmap.svg")
    names = ["runs.csv", "points.csv", "heatmap.png", "heatmap.svg"]
    if note is None:
        names.insert(1, "runs.parquet")
    return {n: final / n for n in names}, note


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _write_csv(path: Path, cols, rows) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in cols])
    path.write_text(buf.getvalue(), encoding="utf-8")


def _write_parquet(path: Path, cols, rows) -> str | None:
    """Write the table as Parquet; returns None, or why it was not written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return "runs.parquet not written: it needs pyarrow (pip install 'phalanx[cluster]')"
    data = {}
    for c in cols:
        values = [row.get(c) for row in rows]
        if c in ("run", "engine"):
            data[c] = pa.array(values, type=pa.string())
        elif c in ("point", "seed"):
            data[c] = pa.array(values, type=pa.int64())
        else:
            data[c] = pa.array([None if v is None else float(v) for v in values],
                               type=pa.float64())
    pq.write_table(pa.table(data), path)
    return None


def read_table(path) -> list[dict]:
    """Read ``runs.csv`` back: a list of rows with numbers as float (empty cells: None)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        rows = []
        for raw in reader:
            row = {}
            for k, v in raw.items():
                if k in ("run", "engine"):
                    row[k] = v
                elif k in ("point", "seed"):
                    row[k] = int(v)
                else:
                    row[k] = None if v == "" else float(v)
            rows.append(row)
    return rows


def point_means(rows, grid: dict, metric: str, keys=None) -> list[tuple]:
    """Per combination of the values of ``keys`` (default: every grid key), in grid order:
    ``(values, mean, std, count, undefined)`` of ``metric`` over the runs there.  Undefined
    values (None/NaN: e.g. a settling time that never comes) are left out of the mean and
    counted; a combination with no defined value has mean NaN."""
    keys = list(grid) if keys is None else list(keys)
    groups = {combo: [] for combo in itertools.product(*(grid[k] for k in keys))}
    for row in rows:
        groups[tuple(float(row[k]) for k in keys)].append(row.get(metric))
    out = []
    for combo, values in groups.items():
        vals = np.array([np.nan if v is None else float(v) for v in values], dtype=float)
        ok = vals[np.isfinite(vals)]
        mean = float(ok.mean()) if ok.size else math.nan
        std = float(ok.std()) if ok.size else math.nan
        out.append((dict(zip(keys, combo, strict=True)), mean, std, len(values),
                    int(vals.size - ok.size)))
    return out


def _label(key: str) -> str:
    return f"{key} ({GRID_KEYS[key][1]})"


def _fmt(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:g}"


def sweep_figure(rows, grid: dict, metric: str, seeds: int):
    """The figure of a sweep (matplotlib Figure, not attached to pyplot).

    * one grid key: a line plot of the mean of ``metric`` over the seeds (error bars: the
      standard deviation) against the key's values;
    * two keys: a heat map of that mean, the first key along x, the second along y, each
      cell annotated;
    * more keys: one heat map per pair of keys, each averaged over the seeds and over the
      other keys.
    """
    from matplotlib.figure import Figure

    keys = list(grid)
    unit = metric_unit(metric)
    what = f"{metric} ({unit})" if unit else metric
    if len(keys) == 1:
        (key,) = keys
        means = point_means(rows, grid, metric)
        fig = Figure(figsize=(6.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
        xs = np.array(grid[key], dtype=float)
        order = np.argsort(xs)
        m = np.array([r[1] for r in means])[order]
        s = np.array([r[2] for r in means])[order]
        finite = np.isfinite(xs[order])
        ax.errorbar(xs[order][finite], m[finite], yerr=s[finite], marker="o", capsize=3)
        pos = xs[np.isfinite(xs)]
        if pos.size > 1 and pos.min() > 0 and pos.max() / pos.min() >= 20:
            ax.set_xscale("log")
        ax.set_xlabel(_label(key))
        ax.set_ylabel(f"mean {what}")
        ax.set_title(f"{metric}: mean and std over {seeds} seed{'s' * (seeds != 1)}")
        ax.grid(True, alpha=0.3)
        return fig
    pairs = list(itertools.combinations(keys, 2))
    ncols = min(3, len(pairs))
    nrows = math.ceil(len(pairs) / ncols)
    fig = Figure(figsize=(5.2 * ncols, 4.2 * nrows), layout="constrained")
    for i, (kx, ky) in enumerate(pairs):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        means = point_means(rows, grid, metric, keys=(kx, ky))
        z = np.array([r[1] for r in means]).reshape(len(grid[kx]), len(grid[ky])).T
        mesh = ax.pcolormesh(np.arange(len(grid[kx]) + 1) - 0.5,
                             np.arange(len(grid[ky]) + 1) - 0.5,
                             np.ma.masked_invalid(z), cmap="viridis", shading="flat")
        finite = z[np.isfinite(z)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for (iy, ix), v in np.ndenumerate(z):
            ax.text(ix, iy, "n/a" if not np.isfinite(v) else f"{v:.3g}", ha="center",
                    va="center", fontsize=8, color="black" if np.isfinite(v) and v > mid
                    else "white")
        ax.set_xticks(range(len(grid[kx])), [_fmt(v) for v in grid[kx]])
        ax.set_yticks(range(len(grid[ky])), [_fmt(v) for v in grid[ky]])
        ax.set_xlabel(_label(kx))
        ax.set_ylabel(_label(ky))
        others = [k for k in keys if k not in (kx, ky)]
        extra = f" and {', '.join(others)}" if others else ""
        ax.set_title(f"mean over {seeds} seed{'s' * (seeds != 1)}{extra}", fontsize=10)
        fig.colorbar(mesh, ax=ax, label=what)
    fig.suptitle(f"{metric}")
    return fig
