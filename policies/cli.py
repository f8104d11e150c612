"""The ``safeshield`` command line: one subcommand per job.

Each job module exposes ``register(subparsers)``, which adds its parser and sets
``func(args) -> int``; this module only assembles them and turns input errors into one line.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from safeshield_env.errors import SafeShieldError

#: Modules providing subcommands, in help order.
COMMAND_MODULES: tuple[str, ...] = (
    "policies.demo",
    "policies.reproduce",
    "policies.fit",
    "policies.train",
    "policies.evaluate",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    ap = argparse.ArgumentParser(
        prog="safeshield", description="safeshield: formally safe robot motion beside people"
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input ends with a one-line error naming it (exit code 2)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SafeShieldError as exc:
        print(f"safeshield: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("safeshield: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
