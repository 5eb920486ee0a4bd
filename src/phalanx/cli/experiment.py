"""Experiment commands: ``experiment robustness``.

    phalanx experiment robustness                  # writes out/robustness
    phalanx experiment robustness --out DIR --quick
"""

from __future__ import annotations

from pathlib import Path

ORDER = 60


def register(sub) -> None:
    exp = sub.add_parser(
        "experiment", help="reproducible experiments (robustness: virtual vs. actual leader)",
        description="Reproducible experiments built into phalanx.")
    kinds = exp.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    rob = kinds.add_parser(
        "robustness", help="virtual-leader vs. actual-leader under faults and in a chain "
        "(about a minute; --quick: seconds)",
        description="Takes about a minute (it says how long before it starts); --quick runs "
        "shortened cases in seconds.  Compare the paper's virtual-leader scheme with classic "
        "actual-leader following under (a) a leader failure (and (a') a leader that goes "
        "silent), (b) a kicked follower, (c) pose noise plus measurement delay and (d) a "
        "chain of 5 followers (and (d0) the same chain unperturbed), each run in both modes. "
        "Writes DIR/robustness.csv, DIR/robustness.md, one figure per case (PNG and SVG) and "
        "the scenario files of every run (DIR/scenarios), atomically; the terminal gets "
        "the few lines that answer the question, the full tables are in the files.")
    rob.add_argument("--out", metavar="DIR", help="output folder (default: out/robustness); "
                     "replaced only when the experiment succeeds, and only if it is empty or "
                     "was written by phalanx (it holds a .phalanx-output file)")
    rob.add_argument("--quick", action="store_true",
                     help="short runs and small figures (for tests; not the real numbers)")
    rob.add_argument("--no-progress", action="store_true",
                     help="no progress bar (it is shown only on a terminal anyway)")
    rob.add_argument("--quiet", action="store_true", help="print nothing on success")
    rob.set_defaults(func=cmd_robustness)


def cmd_robustness(args) -> int:
    from ..atomic import check_replaceable
    from ..experiment import CASES, MODES, estimate_seconds, format_brief, run_experiment

    out = Path(args.out) if args.out else Path("out") / "robustness"
    check_replaceable(out)  # refuse before estimating and running
    if not args.quiet:
        seconds = estimate_seconds(args.quick)
        print(f"robustness: {len(CASES) * len(MODES)} runs and {len(CASES)} figures, about "
              f"{_duration(seconds)} here" + ("" if args.quick else " (--quick: seconds)"),
              flush=True)
    out, rows = run_experiment(out, quick=args.quick,
                               progress=False if args.no_progress else None)
    if not args.quiet:
        print(format_brief(rows))
        print("the full tables: robustness.md and robustness.csv; a figure per case")
        print(f"wrote {out}")
    return 0


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{max(1, round(seconds)):d} s"
    return f"{seconds / 60:.0f} min"
