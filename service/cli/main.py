"""`cableplug`: the command line.

Subcommands are discovered: every module of the package ``service.cli`` with a
``register(subparsers)`` function becomes ``cableplug <cmd>``, and every module of
``service.bench`` (micro-benchmarks) and ``service.experiments`` (the paper's experiments) with
one becomes ``cableplug bench <name>``. Each parser sets ``func``
(``func(args) -> int`` exit code). A module that fails to import does not break the others: its
command (named after the module) prints the import error when used, and exits 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
import traceback
from collections.abc import Callable, Sequence
from importlib import metadata

from service.cli.logs import setup_logging

SKIP = {"main", "logs", "output", "common"}
"""Helper modules of ``service.cli`` that are not commands (they have no ``register``)."""
EXTRAS = {"service.experiments": "experiments"}
"""Command packages whose dependencies are a pip extra, not the base install."""


def version() -> str:
    try:
        return metadata.version("cableplug")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def _broken(name: str, error: str) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        print(f"cableplug: the command '{name}' is not available: {error}", file=sys.stderr)
        return 2

    return run


def discover(package: str, subparsers: argparse._SubParsersAction, skip: set[str]) -> None:
    """Register the commands of every module of ``package`` (see module docstring)."""
    pkg = importlib.import_module(package)
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name in skip or info.name.startswith("_"):
            continue
        try:
            module = importlib.import_module(f"{package}.{info.name}")
            register = getattr(module, "register", None)
            if register is None:
                continue
            register(subparsers)
        except Exception as e:  # a broken module must not take the other commands with it
            error = f"{type(e).__name__}: {e}"
            if isinstance(e, ModuleNotFoundError) and package in EXTRAS:
                error += f" (install the extra: pip install 'cableplug[{EXTRAS[package]}]')"
            logging.getLogger("cableplug.cli").debug("%s.%s: %s", package, info.name, error)
            name = info.name.replace("_", "-")
            if name not in subparsers.choices:
                p = subparsers.add_parser(name, help=f"(unavailable: {error})", add_help=False)
                p.set_defaults(func=_broken(name, error), _any_arguments=True)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cableplug",
        description="Unplug a power cable and plug it into another socket with a Kinova JACO v2 "
        "from RGB-D feedback (the DRC Plug Task), in the simulator or on hardware.",
    )
    parser.add_argument("--version", action="version", version=f"cableplug {version()}")
    parser.add_argument(
        "--log-level",
        default="info",
        choices=["debug", "info", "warning", "error"],
        help="log level (default: info)",
    )
    parser.add_argument(
        "--log-format",
        default="text",
        choices=["text", "json"],
        help="text for people (default), json: one JSON object a line (journald)",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    bench = commands.add_parser("bench", help="benchmarks and experiments (cableplug bench -h)")
    benches = bench.add_subparsers(dest="bench", metavar="NAME")
    bench.set_defaults(func=lambda args: _usage(bench))
    discover("service.bench", benches, skip=set())
    discover("service.experiments", benches, skip=set())
    discover("service.cli", commands, skip=SKIP)
    return parser


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, set up logging, run the command; its exit code."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "_any_arguments", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    setup_logging(args.log_level, args.log_format)
    func = getattr(args, "func", None)
    if func is None:
        return _usage(parser)
    try:
        return int(func(args) or 0)
    except KeyboardInterrupt:
        print("cableplug: interrupted", file=sys.stderr)
        return 130
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else 1
    except Exception as e:
        logging.getLogger("cableplug.cli").debug("%s", traceback.format_exc())
        print(f"cableplug {args.command}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
