"""What the subcommands share: one-line argument errors, argument types, the pile options, and one way to run
long work under a progress bar that Ctrl-C and SIGTERM stop cleanly."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from binpick.core.errors import BinpickError, Terminated


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        command = self.prog.split()[-1]
        where = "binpick --help" if command == "binpick" else f"binpick {command} --help"
        self.exit(2, f"binpick: error: {message} (see {where})\n")


def positive_int(text: str) -> int:
    value = whole(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def port(text: str) -> int:
    value = whole(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a TCP port is 1 to 65535, got {value}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be above 0, got {value}")
    return value


def whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None


def seed(text: str) -> int:
    value = whole(text)
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"seeds are whole numbers from 0 to 2**32 - 1, got {value}")
    return value


def out_dir(text: str) -> Path:
    from binpick.experiments.outdir import check_out_dir

    try:
        return check_out_dir(text)
    except BinpickError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_config_options(
    parser, what: str = "YAML config: a file, or a packaged one by name (default cell_default)"
) -> None:
    parser.add_argument("--config", type=Path, help=what)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key")


def add_pile_options(parser) -> None:
    """The piles that `dataset` and `trials` drop: which objects, how many, which seed stream; and how to run."""
    parser.add_argument(
        "--object-set", default="random_train", help="objects to use (default random_train; random_test for val)"
    )
    parser.add_argument("--min-objects", type=positive_int, default=4, help="smallest pile (default 4)")
    parser.add_argument("--max-objects", type=positive_int, default=30, help="largest pile (default 30)")
    parser.add_argument("--seed-offset", type=seed, default=0, help="seed stream; use a different one per split")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="worker processes")
    add_config_options(parser, "cell YAML config (camera, hand, totes, scene physics)")


def pile_fields(args) -> tuple:
    """(object set, min objects, max objects, seed offset) from add_pile_options' flags, checked."""
    if args.min_objects > args.max_objects:
        raise BinpickError("--min-objects must not exceed --max-objects")
    return args.object_set, args.min_objects, args.max_objects, args.seed_offset


def under_progress(label: str, work, kept: str):
    """`work(bar)` under a progress bar: (its result, None). Ctrl-C or SIGTERM stop it with one line saying
    what was kept (`kept`): then (None, exit status)."""
    from binpick.observe.display import TaskProgress

    bar = TaskProgress(label)
    try:
        return work(bar), None
    except (KeyboardInterrupt, Terminated) as exc:
        bar.close()  # before the message, so that the live bar does not overwrite it
        term = isinstance(exc, Terminated)
        print(f"{'terminated' if term else 'interrupted'}; {kept}", file=sys.stderr)
        return None, 143 if term else 130
    finally:
        bar.close()


def episode_counts(counts: dict) -> str:
    return f"{counts['error']} errored" if counts["error"] else ""


def print_table(head, rows) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(*head)
    for r in rows:
        table.add_row(*r)
    Console().print(table)
