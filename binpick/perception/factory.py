"""Proposers by name: the registered ones (perception/proposers.py's table), `MODULE:FACTORY`, or a name an installed
package registers in the entry-point group `binpick.proposers`; and the proposer a config section describes."""

from __future__ import annotations

import importlib
from collections.abc import Callable

from binpick.core.errors import BinpickError, one_line
from binpick.perception.grasp import Proposer
from binpick.perception.guard import Guarded, within
from binpick.perception.proposers import PROPOSERS, UNKNOWN_COST_S

ENTRY_POINTS = "binpick.proposers"


def build_proposer(section) -> Proposer:
    """The proposer a `perception` config section (or a fallback's) describes, built with its own fields. A
    plugin's factory is the user's code: it runs under the same time limit as its calls."""
    options = section.factory_options()
    if not section.guarded:
        return make_proposer(section.proposer, **options)
    proposer = within(lambda: make_proposer(section.proposer, **options), section.timeout_s,
                      f"proposer '{section.proposer}': its factory took over {section.timeout_s:g} s; "
                      "raise perception.timeout_s if it needs longer")  # fmt: skip
    return Guarded(proposer, section.proposer, section.timeout_s)


def make_proposer(name: str, **options) -> Proposer:
    """A proposer by name, its factory called with the options; what it returns must be a callable from
    PerceptionRequest to a list of Grasp."""
    factory = resolve_factory(name)
    try:
        proposer = factory(**options)
    except BinpickError:
        raise
    except TypeError as exc:
        raise BinpickError(f"proposer '{name}' does not take these options {sorted(options)}: {exc}") from None
    except Exception as exc:  # noqa: BLE001  (the plugin's own code failed: name it, in one line)
        raise BinpickError(f"proposer '{name}': its factory raised {one_line(exc)}") from None
    if not callable(proposer):
        raise BinpickError(f"proposer '{name}': its factory returned {type(proposer).__name__}, not a callable")
    return proposer


def resolve_factory(name: str) -> Callable[..., Proposer]:
    if name in PROPOSERS:
        module, _, attr = PROPOSERS[name].factory.partition(":")
        return getattr(importlib.import_module(module), attr)
    if ":" in name:
        return _import_factory(name)
    points = {ep.name: ep for ep in _entry_points()}
    if name in points:
        try:
            return points[name].load()
        except Exception as exc:  # noqa: BLE001  (someone else's package: say which, in one line)
            raise BinpickError(f"proposer '{name}' ({points[name].value}) failed to load: {one_line(exc)}") from None
    known = sorted({*PROPOSERS, *points})
    raise BinpickError(
        f"unknown proposer '{name}'; choose one of: {', '.join(known)}, or give MODULE:FACTORY for your own"
    )


def resolve_plugin(name: str) -> None:
    """A plugin's factory found (its module imported), or a one-line error; a registered name needs nothing. A
    sweep calls this once before its first episode, so that a typo is one line and not an error per episode."""
    if name not in PROPOSERS:
        resolve_factory(name)


def known_plugin(name: str) -> bool:
    """Whether a name could be a plugin, without importing it: MODULE:FACTORY or an entry-point name."""
    return ":" in name or name in PROPOSERS or name in {ep.name for ep in _entry_points()}


def slot_of(name: str) -> float:
    """The compute slot the cell charges for this proposer in-process, so that served picks match."""
    entry = PROPOSERS.get(name)
    if entry is None or not entry.slot_known:
        return UNKNOWN_COST_S
    return entry.config().slot_s()


def _import_factory(spec: str):
    import os
    import sys

    module_name, _, attr = spec.partition(":")
    if not module_name or not attr.isidentifier():
        raise BinpickError(f"proposer '{spec}': expected MODULE:FACTORY, e.g. myprop:make")
    top = module_name.split(".")[0]
    if top in sys.stdlib_module_names or top in sys.builtin_module_names:
        # A config names code to run: `os:system` would run a shell command from a YAML file.
        raise BinpickError(f"proposer '{spec}': {top} is a standard-library module, not a policy; name your own "
                           "module's factory, e.g. myprop:make")  # fmt: skip
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # a module beside the user, as `python -m` would find it
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise BinpickError(
                f"proposer '{spec}': no module '{module_name}' in {os.getcwd()} or on the Python path"
            ) from None
        raise BinpickError(f"proposer '{spec}': importing {module_name} failed: {one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001  (the user's module: one line, not our traceback)
        raise BinpickError(f"proposer '{spec}': importing {module_name} failed: {one_line(exc)}") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise BinpickError(f"proposer '{spec}': {module_name} has no callable '{attr}'")
    home = getattr(factory, "__module__", None)
    if home != module_name:
        # An import re-exported (`from subprocess import call as make`) is someone else's code, not a policy.
        where = f"; name it where it is defined: {home}:{attr}" if isinstance(home, str) else ""
        raise BinpickError(f"proposer '{spec}': '{attr}' is not defined in {module_name}{where}")
    return factory


def _entry_points():
    from importlib.metadata import entry_points

    return entry_points(group=ENTRY_POINTS)
