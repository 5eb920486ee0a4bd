"""Bounded memory: recordings stream to ``record_dir`` chunk by chunk, in every loop.

* The realistic loop (a [model], faults, events, actual-leader robots) gives the same arrays
  whether it records into memory or streams to disk, whatever the chunk size.
* Its peak memory (tracemalloc, to which numpy reports its allocations) grows with the chunk,
  not with the run: 4x the steps give 4x the recording on disk at the same peak.
* A reduced version of the slow 10^5 x 10^4 test of ``test_engines.py``: 10^4 robots streamed
  through the ideal engines stay under a bound derived from their chunk sizes, several times
  smaller than the recording they write.
"""

from __future__ import annotations

import gc
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import phalanx
import phalanx.engines.numpy as numpy_engine
from phalanx import FIELDS
from phalanx.engines import numba_available
from phalanx.scenarios import parse_scenario
from phalanx.simulation.recording import ChunkBuffer, MemoryRecorder

F8 = 8  # bytes per float64
MIB = 1 << 20


def realistic_text(n: int, t_end: float, *, dt: float = 0.01, record_dt: float | None = None,
                   columns: int = 10) -> str:
    """n robots in a grid behind a turning leader, on a lagged plant with measurement noise,
    delay, lost packets, a kick, a block and actual-leader chains (every third robot behind
    the first row follows the robot ahead of it)."""
    robots = []
    for i in range(n):
        row, col = divmod(i, columns)
        if row and i % 3 == 0:
            robots.append(f'[[robots]]\nname = "r{i}"\noffset = [-0.5, 0.0]\n'
                          f'reference = "actual-leader"\nleader = "r{i - columns}"\n')
        else:
            robots.append(f'[[robots]]\nname = "r{i}"\n'
                          f'offset = [{-0.5 * row}, {0.5 * col - 0.25 * (columns - 1)}]\n')
    rec = f"record_dt = {record_dt}\n" if record_dt is not None else ""
    return f"""name = "memory"
[simulation]
t_end = {t_end}
dt = {dt}
{rec}
[controller]
k_x = 1.0
k_y = 20.0
k_theta = 0.5

[leader]
start = [0.0, 0.0, 0.0]
segments = [{{ duration = 1000.0, v = 0.2, omega = 0.1 }}]

[model]
type = "lagged"
tau_v = 0.05
tau_omega = 0.05

[faults]
pose_noise = [0.001, 0.001, 0.002]
delay = 1
drop_measurement = 0.1
drop_command = 0.1
command_timeout = 0.05
seed = 3

[[events]]
type = "kick"
robot = "r3"
at = 0.25
dx = 0.05

[[events]]
type = "block"
robot = "r5"
start = 0.1
end = 0.3

{"".join(robots)}"""


def realistic(n: int, t_end: float, **kw):
    scenario = parse_scenario(realistic_text(n, t_end, **kw), file="memory.toml")
    if scenario.ideal:
        raise AssertionError("the test scenario must run the realistic loop")
    return scenario


def traced(fn):
    """``fn()`` and the peak memory (bytes) traced while it ran."""
    gc.collect()
    tracemalloc.start()
    try:
        out = fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return out, peak


def on_disk(folder: Path) -> int:
    return sum((folder / f"{f}.npy").stat().st_size for f in FIELDS)


# -- the realistic loop: same arrays, bounded memory --------------------------------------

class _Lists:
    """A recorder that keeps a copy of every chunk it is given."""

    def __init__(self):
        self.chunks = []

    def append(self, chunk):
        self.chunks.append({f: np.array(a) for f, a in chunk.items()})


def test_chunk_buffer_hands_over_full_chunks_then_the_rest():
    rec = _Lists()
    buf = ChunkBuffer(rec, 3, (2,))
    rows = [{f: np.array([10.0 * k + j, -k - j]) for j, f in enumerate(FIELDS)}
            for k in range(8)]
    for row in rows:
        buf.add(row)
    assert [len(c["x"]) for c in rec.chunks] == [3, 3]
    buf.flush()
    buf.flush()  # nothing left: no empty chunk
    assert [len(c["x"]) for c in rec.chunks] == [3, 3, 2]
    for f in FIELDS:
        np.testing.assert_array_equal(np.concatenate([c[f] for c in rec.chunks]),
                                      np.stack([r[f] for r in rows]))
    with pytest.raises(ValueError, match="rows"):
        ChunkBuffer(MemoryRecorder(1, (2,)), 0, (2,))


@pytest.mark.parametrize("record", ["every", "final"])
def test_realistic_run_records_the_same_arrays_in_memory_and_streamed(tmp_path, monkeypatch,
                                                                      record):
    n = 30
    scenario = realistic(n, 0.6, record_dt=0.02)  # 31 recorded rows
    runs = {"memory": phalanx.simulate(scenario, record=record),
            "disk": phalanx.simulate(scenario, record=record, record_dir=tmp_path / "a")}
    for rows in (1, 7):  # chunks of 1 row, and of 7 (31 = 4 x 7 + 3: a partial last one)
        monkeypatch.setattr(numpy_engine, "_CHUNK", rows * n)
        assert numpy_engine.chunk_steps(n) == rows
        runs[f"memory/{rows}"] = phalanx.simulate(scenario, record=record)
        runs[f"disk/{rows}"] = phalanx.simulate(scenario, record=record,
                                                record_dir=tmp_path / f"b{rows}")
    ref = runs.pop("memory")
    assert ref["x"].shape == ((31, n) if record == "every" else (1, n))
    assert np.all(np.isfinite(ref["V"]))
    for name, r in runs.items():
        np.testing.assert_array_equal(r.t, ref.t, err_msg=name)
        for f in FIELDS:
            np.testing.assert_array_equal(np.asarray(r[f]), ref[f], err_msg=f"{name}: {f}")
        for f in ("x", "y", "theta"):
            np.testing.assert_array_equal(r.final[f], ref.final[f], err_msg=name)
    assert isinstance(runs["disk/7"]["x"], np.memmap)


def test_realistic_peak_memory_grows_with_the_chunk_not_the_run(tmp_path, monkeypatch):
    n, rows, t_end = 100, 20, 1.0  # 101 and 401 recorded rows, chunks of 20 rows
    monkeypatch.setattr(numpy_engine, "_CHUNK", rows * n)
    phalanx.simulate(realistic(n, 0.05), record_dir=tmp_path / "warm")  # imports, caches
    peaks, sizes = [], []
    for k, length in enumerate((t_end, 4 * t_end)):
        scenario = realistic(n, length)
        folder = tmp_path / f"run{k}"
        r, peak = traced(lambda s=scenario, d=folder: phalanx.simulate(s, record_dir=d))
        assert r["x"].shape == (round(length / 0.01) + 1, n)
        del r
        peaks.append(peak)
        sizes.append(on_disk(folder))
    chunk = rows * n * len(FIELDS) * F8  # the buffer of one chunk: 224 kB
    assert sizes[1] > 3.9 * sizes[0] and sizes[0] > 4 * chunk  # several chunks per run
    # The recording grows by 14 x 100 float64 per step; the peak may grow only by what is per
    # step and not per robot (the time grid, the record mask, the recorded times and the
    # leader's 5 fields, with their temporaries): at most 64 float64 per step, 1/22 of that.
    extra_steps = round(3 * t_end / 0.01)
    assert sizes[1] - sizes[0] == extra_steps * n * len(FIELDS) * F8
    assert peaks[1] - peaks[0] < 64 * F8 * extra_steps, (peaks, sizes)
    assert peaks[1] < sizes[1] / 2, (peaks, sizes)


# -- the ideal engines: 10^4 robots streamed (a reduced version of the slow test) ---------

def grid_text(n: int, steps: int, record_every: int) -> str:
    """The slow test's scenario (a grid behind a slow circle), with n robots and ``steps``
    control periods of 0.01 s."""
    return f"""name = "grid"
[simulation]
t_end = {steps * 0.01}
dt = 0.01
record_dt = {record_every * 0.01}
[controller]
k_x = 1.0
k_y = 40.0
k_theta = 0.25
[leader]
path = "circle"
radius = 300.0
period = 20000.0
[formation]
shape = "grid"
count = {n}
columns = 100
spacing = 0.3
start = {{ scatter = {{ radius = 0.1, heading = 0.3, seed = 1 }} }}
"""


def numpy_bound(n: int, every: int) -> int:
    """An upper bound of the numpy engine's memory, counted from ``run_zoh``: per step of a
    chunk, the virtual robots (7 fields) of this chunk and of the last one, and ~4 temporaries
    of eqs. (4)-(8); per recorded row, the states (5), the recorded virtual robots (7), the
    errors (3), V and ~5 temporaries; plus 48 float64 per robot (poses, gains, offsets,
    the final poses) and 1 MiB."""
    steps = numpy_engine.chunk_steps(n)
    rows = -(-steps // every) + 1
    return (18 * steps + 21 * rows + 48) * n * F8 + MIB


def numba_bound(n: int, every: int) -> int:
    """The numba engine's: its output of one chunk (the 14 fields of the recorded rows) twice
    (the last chunk's is alive while the next is allocated), one field's copy, the leader's
    samples, plus 48 float64 per robot and 1 MiB."""
    import phalanx.engines.numba as numba_engine

    steps = max(1, numba_engine._CHUNK // n)
    rows = -(-steps // every) + 1
    return ((2 * len(FIELDS) + 1) * rows + 48) * n * F8 + 16 * steps * F8 + MIB


@pytest.mark.parametrize("engine, steps, every, bound", [
    ("numpy", 300, 1, numpy_bound),
    pytest.param("numba", 2400, 20, numba_bound, marks=pytest.mark.skipif(
        not numba_available(), reason="numba is not installed")),
])
def test_1e4_robots_streamed_stay_within_one_chunk(tmp_path, engine, steps, every, bound):
    n = 10_000
    scenario = phalanx.parse_scenario(grid_text(n, steps, every))
    phalanx.simulate(scenario.with_simulation(t_end=0.02), engine=engine, record="none")
    r, peak = traced(lambda: phalanx.simulate(scenario, engine=engine, record_dir=tmp_path))
    assert r.engine == engine
    rows = steps // every + 1
    assert r["x"].shape == (rows, n) and np.all(np.isfinite(r["x"][-1]))
    del r
    size = on_disk(tmp_path)
    assert size >= rows * n * len(FIELDS) * F8
    limit = bound(n, every)
    assert size > 3 * limit  # the whole recording is several times the bound
    assert peak < limit, f"peak {peak / MIB:.1f} MiB, bound {limit / MIB:.1f} MiB"
