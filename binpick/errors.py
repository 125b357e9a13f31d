"""The one error type a user can cause. The CLI prints it as a single line."""


class BinpickError(Exception):
    """Bad input: a flag, a config, a mesh or a layout the user can fix."""
