"""The ``phalanx`` command line.

    phalanx run paper                  # the seed paper's section IV simulation
    phalanx run FILE.toml --out DIR    # any scenario file
    phalanx scenarios                  # the built-in scenarios
    phalanx check FILE.toml            # validate a scenario without running it

Bad input prints one line on stderr and exits with code 2; no traceback, no output folder.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="phalanx", description="Leader-follower formation control of "
                     "non-holonomic mobile robots by virtual-robot tracking.")
    parser.add_argument("--version", action="version", version=f"phalanx {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="simulate a scenario and write its data and figures",
                         description="Simulate a scenario (a built-in name such as 'paper', "
                         "or a TOML file) and write DIR/trajectory.csv, DIR/leader.csv, "
                         "DIR/run.json and the figures. Options override the file.")
    run.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    run.add_argument("--out", metavar="DIR", help="output folder (default: out/<name>); "
                     "replaced only when the run succeeds")
    run.add_argument("--dt", type=_float, metavar="S", help="control period dt, s (also sets "
                     "record_dt where the file left it equal to dt)")
    run.add_argument("--t-end", type=_float, metavar="S", help="end time t_end, s")
    run.add_argument("--record-dt", type=_float, metavar="S",
                     help="recording period, s (a whole multiple of dt)")
    run.add_argument("--mode", choices=("zoh", "continuous"), help="simulation mode")
    run.add_argument("--no-plots", action="store_true", help="write data only, no figures")
    run.add_argument("--quiet", action="store_true", help="print nothing on success")

    sub.add_parser("scenarios", help="list the built-in scenarios")

    check = sub.add_parser("check", help="validate a scenario file without running it")
    check.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    return parser


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip(".") or "scenario"


def cmd_run(args) -> int:
    from .results import format_summary, summary_rows
    from .rundir import write_run
    from .scenarios import ScenarioError, load_scenario
    from .simulation import simulate

    scenario = load_scenario(args.scenario)
    try:
        scenario = scenario.with_simulation(dt=args.dt, t_end=args.t_end, mode=args.mode,
                                            record_dt=args.record_dt)
    except ScenarioError as err:
        raise ScenarioError(f"{err.message} (with the command-line options)",
                            f"simulation.{err.key}", scenario.source) from None
    out = Path(args.out) if args.out else Path("out") / _safe_name(scenario.name)
    result = simulate(scenario, progress=None)
    rows = summary_rows(result)
    write_run(result, out, plots=not args.no_plots, summary=rows)
    if not args.quiet:
        print(f"{scenario.name}: {len(result.names)} robots, t = 0..{scenario.simulation.t_end:g}"
              f" s, dt = {scenario.simulation.dt:g} s, mode {result.mode}")
        print(format_summary(rows))
        print(f"wrote {out}")
    return 0


def cmd_scenarios(args) -> int:
    from .scenarios import builtin_names, load_scenario

    names = builtin_names()
    width = max(map(len, names))
    for name in names:
        print(f"{name.ljust(width)}  {load_scenario(name).description}")
    return 0


def cmd_check(args) -> int:
    from .scenarios import load_scenario

    s = load_scenario(args.scenario)
    print(f"{s.source}: ok ({s.n_robots} robots, {len(s.leader.segments)} segments, "
          f"t_end {s.simulation.t_end:g} s)")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    commands = {"run": cmd_run, "scenarios": cmd_scenarios, "check": cmd_check}
    try:
        return commands[args.command](args)
    except (ValueError, OSError) as exc:
        message = " ".join(str(exc).split()) or type(exc).__name__
        sys.stderr.write(f"phalanx: error: {message}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("phalanx: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
