"""The `handing-sim` parser and entry point. Exit status 0 on success, 2 on a user error (one
line on stderr, no traceback), 1 on an internal failure."""

from __future__ import annotations

import argparse
import errno
import sys
from collections.abc import Sequence

from handing_sim import __version__
from handing_sim.cli import (
    experiment,
    planning,
    policies,
    replay,
    scenario,
    studies,
    trial,
    validation,
)
from handing_sim.core.errors import UserError

_ENVIRONMENT_ERRORS = {
    errno.ENOSPC,
    errno.EDQUOT,
    errno.EFBIG,
    errno.EROFS,
    errno.EACCES,
    errno.EPERM,
    errno.ENOTDIR,
    errno.EISDIR,
    errno.EEXIST,
    errno.ENAMETOOLONG,
    errno.ELOOP,
}

# One module per group of commands, in the order `--help` lists them.
GROUPS = (experiment, trial, studies, scenario, policies, planning, replay, validation)


def build_parser() -> argparse.ArgumentParser:
    """The `handing-sim` parser with every group's subcommands."""
    parser = argparse.ArgumentParser(
        prog="handing-sim",
        description="Simulate a robot handing flyers to walking pedestrians (Shi et al. 2013).",
    )
    parser.add_argument("--version", action="version", version=f"handing-sim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; `argv` None: the program's own arguments (the `handing-sim` script),
    after which the process exits."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = int(args.func(args) or 0)
        if argv is None:
            _before_exit()
        return status
    except UserError as exc:
        print(f"handing-sim: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # The machine's trouble, not the program's (a full disk, a read-only or missing
        # folder): one line. Results-folder writes report it themselves, with advice.
        if exc.errno not in _ENVIRONMENT_ERRORS:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"handing-sim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        hint = f" re-run with --out {out} to resume" if out else ""
        print(f"handing-sim: interrupted; finished trials are kept.{hint}", file=sys.stderr)
        return 130


def _before_exit() -> None:
    """Leave the objects that exist now to the process's end (`gc.freeze`): the garbage
    collector's last passes over the heap of scipy and matplotlib took a quarter of a second of
    the interpreter's exit, which frees the memory anyway. Every file the command wrote is
    closed by now; objects made after this are collected as usual."""
    import gc

    gc.freeze()
