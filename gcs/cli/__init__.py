"""The `gcs` command line: plan, fly, serve, simulate and benchmark.

Every command reports bad input as one line on stderr and exits with code 2, never
with a traceback; scripts rely on the JSON keys each command documents.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit code 2."""


def write_report(report: Mapping[str, Any], as_json: bool, text: Callable[[Any], str]) -> None:
    """A command's result on stdout: one JSON object (``--json``, for scripts) or text."""
    if as_json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(text(report))


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not argparse's usage block
        raise UsageError(f"{self.prog}: {message}")


#: Subcommands and the modules that define them (imported only when used, so that
#: `gcs plan` does not pay for the server's or the simulator's imports).
COMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("gcs.cli.plan", "plan a mission and print its report"),
    "fly": ("gcs.cli.fly", "fly a mission on the JSBSim aircraft, the point mass or PX4"),
    "sitl": ("gcs.cli.sitl", "serve a simulated PX4 fixed-wing over MAVLink"),
    "serve": ("gcs.cli.serve", "serve the ground station: REST API, telemetry, 3D view"),
    "bench": ("bench.cli", "run a benchmark (controller, planner, flight, server)"),
}


def build_parser(only: str | None = None) -> _Parser:
    parser = _Parser(prog="gcs", description="Fixed-wing ground station.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module, help_text) in COMMANDS.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        if only is None or only == name:
            importlib.import_module(module).add_arguments(cmd)
        else:  # keep `gcs --help` cheap: other commands' options load when used
            cmd.add_argument("args", nargs=argparse.REMAINDER)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(command if command in COMMANDS else None)
        args = parser.parse_args(argv)
        run: Callable[[argparse.Namespace], int] = importlib.import_module(
            COMMANDS[args.command][0]
        ).run
        return int(run(args) or 0)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
