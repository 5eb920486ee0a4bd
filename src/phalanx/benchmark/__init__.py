"""``phalanx benchmark``: every tracking law on a fixed suite of scenarios.

* :mod:`~phalanx.benchmark.suite` -- the cases, their seeds and the common tuning rule;
* :mod:`~phalanx.benchmark.run` -- one task per (case, law), local or on Dask, resumable,
  each result with its fingerprint;
* :mod:`~phalanx.benchmark.output` -- tables (markdown, CSV), ``benchmark.json`` and the
  comparison of two benchmark folders;
* :mod:`~phalanx.benchmark.figures` -- grouped bars and overlaid paths.

See docs/benchmark.md.
"""

from .output import compare_benchmarks, is_benchmark_folder, markdown_table, read_benchmark
from .run import MAIN_METRICS, fingerprint, run_benchmark, run_task
from .suite import QUICK, SUITE, Case, load_case, nominal_point, select_cases, tuned_gains

__all__ = ["Case", "SUITE", "QUICK", "MAIN_METRICS", "compare_benchmarks", "fingerprint",
           "is_benchmark_folder", "load_case", "markdown_table", "nominal_point",
           "read_benchmark", "run_benchmark", "run_task", "select_cases", "tuned_gains"]
