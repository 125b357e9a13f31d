"""A plugin's proposer is the user's code: each call runs under a time limit, and what it raises is named as its own."""

from __future__ import annotations

import threading

from binpick.core.errors import BinpickError, one_line


class Guarded:
    """Calls `proposer` on a worker thread and waits at most `timeout_s`. A call still running then is left
    behind (a daemon thread: it cannot be stopped from outside, and must not keep the process alive)."""

    def __init__(self, proposer, name: str, timeout_s: float):
        self.proposer, self.label, self.timeout_s = proposer, name, timeout_s

    def __getattr__(self, attr: str):  # the plugin's own attributes (its name, its maps) stay visible
        return getattr(self.proposer, attr)

    def __call__(self, request):
        box: dict = {}

        def call():
            try:
                box["result"] = self.proposer(request)
            except BaseException as exc:  # noqa: BLE001  (handed to the caller's thread below)
                box["error"] = exc

        worker = threading.Thread(target=call, name=f"proposer {self.label}", daemon=True)
        worker.start()
        worker.join(self.timeout_s)
        if worker.is_alive():
            raise BinpickError(
                f"proposer '{self.label}' took over {self.timeout_s:g} s on one call; the episode stops there "
                "(raise perception.timeout_s if it needs longer)"
            )
        if "error" in box:
            exc = box["error"]
            if isinstance(exc, BinpickError):
                raise exc
            raise BinpickError(f"proposer '{self.label}' raised {one_line(exc)}") from None
        return box["result"]
