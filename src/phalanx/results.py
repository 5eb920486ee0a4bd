"""Simulation results: recorded arrays, the trajectory CSV, and the per-robot summary."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np

__all__ = ["FIELDS", "LEADER_FIELDS", "Result", "read_trajectory_csv", "summary_rows",
           "format_summary", "check_recorded"]

#: Per-robot recorded fields, in the column order of trajectory.csv (after t and robot).
#: Poses in m and rad (theta and theta_ref integrated, not wrapped; e_theta wrapped to
#: (-pi, pi]); v, v_ref in m/s; omega, omega_ref in rad/s (v, omega: commanded, after
#: saturation; v_ref, omega_ref: the virtual robot's v_f and omega_f); V from eq. (13).
FIELDS = ("x", "y", "theta", "x_ref", "y_ref", "theta_ref", "v", "omega", "v_ref",
          "omega_ref", "e_x", "e_y", "e_theta", "V")
#: Virtual-leader fields recorded alongside.
LEADER_FIELDS = ("x", "y", "theta", "v", "omega")

SETTLE_BAND = 1e-3  # m, the summary's "stays under 1 mm"


@dataclass(frozen=True)
class Result:
    """Recorded run.

    t : (T,) record times, s.
    names : the N robot names.
    data : field name (see :data:`FIELDS`) -> array shaped (T, N).
    leader : field name (see :data:`LEADER_FIELDS`) -> the virtual leader, shaped (T,).
    scenario : the :class:`~phalanx.scenarios.Scenario` that was run (None if read back
        from a CSV).
    mode : "zoh" or "continuous".
    final : the poses x, y, theta at t_end (whatever was recorded), each shaped like a state.
    engine : the engine that ran it ("numpy" or "numba").

    A batch run (:func:`~phalanx.simulation.simulate_batch`) has fields shaped (T, B, N).
    """

    t: np.ndarray
    names: tuple
    data: dict
    leader: dict = field(default_factory=dict)
    scenario: object = None
    mode: str = "zoh"
    final: dict = field(default_factory=dict)
    engine: str = "numpy"

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def position_error(self) -> np.ndarray:
        """Distance from each robot to its virtual robot, (T, N), m."""
        return np.hypot(self.data["e_x"], self.data["e_y"])

    def index(self, robot: str) -> int:
        try:
            return self.names.index(robot)
        except ValueError:
            raise ValueError(f"robot: no robot named {robot!r}; robots: "
                             f"{', '.join(self.names)}") from None

    def robot(self, name: str) -> dict:
        """All fields of one robot, each shaped (T,)."""
        i = self.index(name)
        return {k: v[:, i] for k, v in self.data.items()}

    def to_csv(self, path, rows_per_block: int = 100_000) -> None:
        """Write trajectory.csv: long format, one row per robot per recorded time, columns
        ``t,robot,`` + :data:`FIELDS`.  Written in blocks of about ``rows_per_block`` rows,
        so memory stays bounded for long, large runs (also from memory-mapped records)."""
        T, N = len(self.t), len(self.names)
        names = np.array(self.names, dtype=object)
        step = max(1, rows_per_block // max(N, 1))
        with open(path, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(("t", "robot") + FIELDS) + "\n")
            for a in range(0, T, step):
                b = min(T, a + step)
                cols = [np.repeat(self.t[a:b], N)] + [
                    np.asarray(self.data[f][a:b]).reshape((b - a) * N) for f in FIELDS]
                block = np.column_stack(cols)
                robots = np.tile(names, b - a)
                fh.write("".join(f"{row[0]!r},{name},{','.join(map(repr, row[1:]))}\n"
                                 for name, row in zip(robots, block.tolist(), strict=True)))

    def leader_to_csv(self, path) -> None:
        """Write the virtual leader (leader.csv): ``t`` + :data:`LEADER_FIELDS`."""
        cols = np.column_stack([self.t] + [self.leader[f] for f in LEADER_FIELDS])
        np.savetxt(path, cols, delimiter=",", header=",".join(("t",) + LEADER_FIELDS),
                   comments="", fmt="%.17g")


def check_recorded(result, fields) -> tuple[np.ndarray, int, int]:
    """Check that ``result`` is a single (not batch) run with at least 2 samples and the
    recorded ``fields``, each shaped (T, N); returns (t, T, N).  Raises ValueError naming
    ``result`` otherwise."""
    t = np.asarray(getattr(result, "t", None), dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("result: needs a 1-D time array t with at least 2 samples")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("result: the record times t must be finite and strictly increasing")
    n = len(result.names)
    if n < 1:
        raise ValueError("result: has no robots")
    for f in fields:
        if f not in result.data:
            raise ValueError(f"result: missing recorded field {f!r}")
        if np.shape(result.data[f]) != (t.size, n):
            raise ValueError(f"result: field {f!r} has shape {np.shape(result.data[f])}, "
                             f"expected {(t.size, n)}")
    if result.scenario is not None and result.scenario.n_robots != n:
        raise ValueError(f"result: its scenario has {result.scenario.n_robots} robots but "
                         f"the result has {n}")
    return t, t.size, n


def read_trajectory_csv(path) -> Result:
    """Read a trajectory.csv written by :meth:`Result.to_csv` back into a Result.

    Raises ValueError naming the file when it is empty, has other columns, or is not one row
    per robot per time in the written order (e.g. a truncated file)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path}: trajectory.csv is empty")
        if tuple(header) != ("t", "robot") + FIELDS:
            raise ValueError(f"{path}: not a phalanx trajectory.csv (expected the columns "
                             f"{','.join(('t', 'robot') + FIELDS)})")
        rows = list(reader)
    if not rows:
        raise ValueError(f"{path}: no data rows")
    names = tuple(dict.fromkeys(r[1] for r in rows))
    N = len(names)
    T, rest = divmod(len(rows), N)
    order = [r[1] for r in rows]
    if rest or order != list(names) * T or any(len(r) != len(header) for r in rows):
        raise ValueError(f"{path}: expected one row per robot ({N}) per recorded time, in "
                         f"order; the file has {len(rows)} rows (truncated or edited?)")
    try:
        nums = np.array([[r[0]] + r[2:] for r in rows], dtype=float).reshape(T, N, -1)
    except ValueError as exc:
        raise ValueError(f"{path}: non-numeric value ({exc})") from None
    if np.any(nums[:, :, 0] != nums[:, :1, 0]):
        raise ValueError(f"{path}: the robots' rows of one time step have different times")
    data = {f: nums[:, :, j + 1].copy() for j, f in enumerate(FIELDS)}
    return Result(t=nums[:, 0, 0].copy(), names=names, data=data)


def summary_rows(result: Result, band: float = SETTLE_BAND) -> list[dict]:
    """Per robot: initial and final position error (m), max |omega| (rad/s), and the time (s)
    after which the position error stays below ``band`` (None if it never does)."""
    err = result.position_error
    rows = []
    for i, name in enumerate(result.names):
        outside = np.flatnonzero(err[:, i] >= band)
        if outside.size == 0:
            settle = float(result.t[0])
        elif outside[-1] == len(result.t) - 1:
            settle = None
        else:
            settle = float(result.t[outside[-1] + 1])
        rows.append({"robot": name, "initial_error": float(err[0, i]),
                     "final_error": float(err[-1, i]),
                     "max_abs_omega": float(np.max(np.abs(result.data["omega"][:, i]))),
                     "settle_time": settle})
    return rows


def format_summary(rows: list[dict], band: float = SETTLE_BAND, most: int = 12) -> str:
    """The summary rows as a plain-text table; past ``most`` robots, only the ``most`` with
    the largest final error, and a line saying so."""
    note = ""
    if len(rows) > most:
        worst = sorted(rows, key=lambda r: -r["final_error"])[:most]
        note = f"\n({most} of {len(rows)} robots shown: those with the largest final error)"
        rows = worst
    head = ("robot", "initial err (m)", "final err (m)", "max |omega| (rad/s)",
            f"settled < {band * 1e3:g} mm (s)")
    body = [(r["robot"], f"{r['initial_error']:.4g}", f"{r['final_error']:.3g}",
             f"{r['max_abs_omega']:.4g}",
             "never" if r["settle_time"] is None else f"{r['settle_time']:.2f}")
            for r in rows]
    widths = [max(len(h), *(len(b[j]) for b in body)) for j, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) if j == 0 else h.rjust(w)
                       for j, (h, w) in enumerate(zip(head, widths, strict=True)))]
    for b in body:
        lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                               for j, (c, w) in enumerate(zip(b, widths, strict=True))))
    return "\n".join(lines) + note
