"""binpick serve: a built-in or plugin proposer behind a policy server."""

from __future__ import annotations

import sys

from binpick.cli.common import port
from binpick.core.errors import BinpickError


def add(sub) -> None:
    sv = sub.add_parser(
        "serve",
        help="serve a grasp policy to binpick run --policy-url, from this process",
        description="Answer grasp requests from binpick run --policy-url tcp://HOST:PORT with a built-in or plugin "
        "proposer, over ZeroMQ. To serve a model of your own without the simulator installed, call "
        "binpick.remote.serve(callable, port) instead. Ctrl-C stops it.",
    )
    sv.add_argument("--proposer", required=True, metavar="NAME|MODULE:FACTORY", help="the policy to serve")
    sv.add_argument("--port", type=port, required=True, help="TCP port to listen on (1-65535)")
    sv.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0 for all)")
    sv.add_argument(
        "--option", action="append", default=[], metavar="KEY=VALUE", help="a keyword option for the factory"
    )
    sv.set_defaults(handler=serve)


def serve(args) -> int:
    from binpick.config import parse_options
    from binpick.core.wire import RemoteError
    from binpick.remote.proposer_server import serve_proposer

    options = parse_options(args.option)
    try:
        serve_proposer(
            args.proposer, args.port, args.host, options,
            ready=lambda url: print(f"serving {args.proposer} on {url}; Ctrl-C to stop", flush=True),
        )  # fmt: skip
    except RemoteError as exc:
        raise BinpickError(str(exc)) from None
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 130
    return 0
