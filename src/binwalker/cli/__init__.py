"""The `binwalker` command line: one command per job; measuring commands take `--json`;
research diagnostics under `binwalker lab` (docs/lab.md).

Each command parses its arguments, calls one library function and prints the result: the
commands' work lives in the library (`binwalker.mission.run`, `binwalker.locomotion.protocol`,
...), not here."""

from __future__ import annotations

import argparse
import sys
from importlib import metadata

from binwalker.cli import lab, user
from binwalker.cli.common import Handler, Parser, add_commands, error, json_output
from binwalker.errors import UserError

DESCRIPTION = (
    "Autonomous litter collection with a legged manipulator in MuJoCo. Measuring commands "
    "take --json; research diagnostics: binwalker lab (docs/lab.md)."
)


def version() -> str:
    """The installed package's version (the source tree's when it is not installed)."""
    try:
        return metadata.version("binwalker")
    except metadata.PackageNotFoundError:
        from binwalker import __version__

        return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="binwalker", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"binwalker {version()}")
    commands = add_commands(parser)
    user.register(commands)
    lab.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command: exit status 0 done, 1 ran but did not complete (e.g. a mission that
    aborted), 2 refused (a user's mistake: one `error: ...` line on stderr), 130 interrupted."""
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, as typed
    handler: Handler = args.func
    try:
        with json_output(bool(getattr(args, "json", False))):
            return handler(args)
    except UserError as exc:
        return error(str(exc))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
