"""The ``sat-attitude`` command line.

Subcommands live with the code they drive: every ``(module, function)``
of :data:`COMMAND_MODULES` adds its own with ``function(subparsers)``.
A module whose optional dependencies are missing still registers its
commands; they fail with a message naming the extra to install.  Every
subcommand's help shows each option's default.

Errors a user can cause (a bad name, a too-short episode, an agent that
does not load) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from agents.errors import USER_ERRORS

__all__ = ["COMMAND_MODULES", "build_parser", "main"]

#: Where the subcommands come from: ``(module, registering function)``,
#: in ``--help`` order.  A module missing from the installation is skipped.
COMMAND_MODULES = (
    ("sat_attitude_bench.commands", "register"),    # list, simulate, evaluate, reproduce-paper, benchmark
    ("baselines.limits", "add_parser"),             # limits
    ("agents.cli", "register"),                     # train
)


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends ``(default: X)`` to each option's help, unless the help
    already says what the default is or there is none to show."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or "default" in text:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """Subcommand parsers show every option's default in ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    """The parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="sat-attitude",
        description="Earth-pointing satellite attitude control without a yaw sensor.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, function in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        getattr(module, function)(sub)
    return parser


def main(argv=None) -> int:
    """Run one subcommand; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, ImportError, *USER_ERRORS) as e:
        print(f"sat-attitude {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sat-attitude {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
