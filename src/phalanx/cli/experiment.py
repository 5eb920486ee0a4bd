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
        "robustness", help="virtual-leader vs. actual-leader under faults and in a chain",
        description="Compare the paper's virtual-leader scheme with classic actual-leader "
        "following under (a) a leader failure (and (a') a leader that goes silent), (b) a "
        "kicked follower, (c) pose noise plus measurement delay and (d) a chain of 5 "
        "followers (and (d0) the same chain unperturbed), each run in both modes. "
        "Writes DIR/robustness.csv, DIR/robustness.md, one figure per case (PNG and SVG) and "
        "the scenario files of every run (DIR/scenarios), atomically.")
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
    from ..experiment import format_table, run_experiment

    out = Path(args.out) if args.out else Path("out") / "robustness"
    out, rows = run_experiment(out, quick=args.quick,
                               progress=False if args.no_progress else None)
    if not args.quiet:
        print(format_table(rows))
        print(f"wrote {out}")
    return 0
