"""Command line: parse -> config -> call, one module per subcommand. No logic lives here."""

from __future__ import annotations

import os
import sys

from binpick.core.errors import BinpickError, Terminated, on_sigterm, one_line, set_stop_handler


def build_parser():
    from binpick.cli import bench, dataset, evaluate, quality, report, run, serve, sweep, train, trials
    from binpick.cli.common import Parser

    parser = Parser(prog="binpick", description="Simulate a bin-picking cell and measure mean picks per hour.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in (run, dataset, sweep, serve, report, bench, train, evaluate, trials, quality):
        command.add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    # From the first moment: a stop while the scene is built or the network loads still releases the
    # output directory and removes a half-written recording.
    set_stop_handler(on_sigterm)  # SIGTERM, and SIGHUP: a closed terminal saves what was done too
    code = _main(argv)
    recording = sys.modules.get("binpick.observe.recording")
    if recording is not None and recording.ABANDONED:
        # A recording's writer is stuck on a full disk, and rerun's exit flush would wait on it forever.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _main(argv: list[str] | None) -> int:
    """The one error path: what a user can fix is one line and exit 2; a bug is one line and exit 1."""
    try:
        args = build_parser().parse_args(argv)
        return args.handler(args)
    except BinpickError as exc:
        print(f"binpick: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the environment's: a path, a permission, a full disk; one line with what was refused
        from binpick.experiments.outdir import shorten

        print(f"binpick: error: {shorten(one_line(exc), 200)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the episode's own handler is in place, e.g. during imports
        print("binpick: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"binpick: terminated{f' {exc}' if str(exc) else ''}", file=sys.stderr)
        return 143
    except Exception as exc:  # noqa: BLE001  (a bug: one line; the report of any episode is already saved)
        print(f"binpick: internal error: {one_line(exc)} (please report it; rerun with BINPICK_DEBUG=1 for the "
              "traceback)", file=sys.stderr)  # fmt: skip
        if os.environ.get("BINPICK_DEBUG"):
            raise
        return 1


__all__ = ["main", "build_parser"]
