"""The one error type a user can cause. The CLI prints it as a single line."""


class BinpickError(Exception):
    """Bad input: a flag, a config, a mesh or a layout the user can fix, or an output that cannot be written.

    `report` carries an episode's report when there is one to show despite the error.
    """

    def __init__(self, message: str, report: dict | None = None):
        super().__init__(message)
        self.report = report


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type, and the first line of its message when it has one."""
    text = str(exc).splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__


class Terminated(BaseException):
    """SIGTERM (how Ray, Slurm, Docker and systemd stop work): stop now and save what is done.

    A BaseException, like KeyboardInterrupt, so that no `except Exception` on the way swallows it.
    """


RETRY_S = 0.05  # how soon a SIGTERM held through an import is delivered again
# The signals that stop a run and save what it did: SIGTERM, and SIGHUP (a closed terminal, a dropped ssh connection).
STOP_SIGNALS = ("SIGTERM", "SIGHUP")


def set_stop_handler(handler) -> dict:
    """Handle every stop signal with `handler` (a callable, SIG_IGN or SIG_DFL); returns the handlers it replaced."""
    import signal

    return {s: signal.signal(s, handler) for s in (getattr(signal, n) for n in STOP_SIGNALS if hasattr(signal, n))}


def restore_stop_handlers(previous: dict) -> None:
    import signal

    for s, handler in previous.items():
        signal.signal(s, handler)


def on_sigterm(signum=None, frame=None):
    """Raise Terminated where the program is; but not inside an import, whose own `except BaseException` (trimesh
    has one) would swallow it, or which would leave a half-made module behind: then again once it is done."""
    import signal

    if _importing(frame):
        signal.signal(signal.SIGALRM, on_sigterm)
        signal.setitimer(signal.ITIMER_REAL, RETRY_S)
        return
    raise Terminated


def _importing(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def script_main(name: str, main) -> int:
    """A benchmarks/ script under the CLI's rules: SIGTERM and SIGHUP stop it as Ctrl-C does, so its worker pools
    close on the way out (none is left orphaned), and a user's error is one line with exit 2."""
    import sys

    set_stop_handler(on_sigterm)
    try:
        return main() or 0
    except BinpickError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{name}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted; what was finished is on disk, rerun the same command to go on", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{name}: terminated; what was finished is on disk, rerun the same command to go on", file=sys.stderr)
        return 143
