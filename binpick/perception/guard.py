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
        late = (f"proposer '{self.label}' took over {self.timeout_s:g} s on one call; the episode stops there "
                "(raise perception.timeout_s if it needs longer)")  # fmt: skip
        try:
            return within(lambda: self.proposer(request), self.timeout_s, late)
        except BinpickError:
            raise
        except Exception as exc:  # noqa: BLE001  (the plugin's own failure, named as its own)
            raise BinpickError(f"proposer '{self.label}' raised {one_line(exc)}") from None


def within(work, timeout_s: float, late: str):
    """`work()` on a daemon thread, waited on at most `timeout_s`; what it raises is raised here, and a call
    still running then is a BinpickError saying `late` (the thread is left behind: it cannot be stopped)."""
    box: dict = {}

    def call():
        try:
            box["result"] = work()
        except BaseException as exc:  # noqa: BLE001  (handed to the caller's thread below)
            box["error"] = exc

    worker = threading.Thread(target=call, name="plugin", daemon=True)
    worker.start()
    worker.join(timeout_s)
    if worker.is_alive():
        raise BinpickError(late)
    if "error" in box:
        raise box["error"]
    return box["result"]
