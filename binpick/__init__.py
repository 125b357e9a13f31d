"""binpick: a PyBullet bin-picking cell that measures picks per hour.

The policy API: `binpick.Grasp`, `binpick.PerceptionRequest` and `binpick.make_proposer(name, **options)`;
see `binpick.perception.grasp` for what a policy receives and must return. `import binpick` also registers
the Gymnasium environment `binpick/BinPick-v0`.
"""

from __future__ import annotations

import importlib.util

__version__ = "0.1.0"
__all__ = ["Grasp", "PerceptionRequest", "Proposal", "make_proposer", "__version__"]

_API = {"Grasp", "PerceptionRequest", "Proposal", "make_proposer"}


def __getattr__(name: str):
    # Lazily: `binpick.remote` must import without scipy, pydantic or the simulator.
    if name in _API:
        from binpick.perception import factory, grasp

        return getattr(factory if name == "make_proposer" else grasp, name)
    raise AttributeError(f"module 'binpick' has no attribute {name!r}")


if importlib.util.find_spec("gymnasium") is not None:
    from gymnasium.envs.registration import register as _register
    from gymnasium.envs.registration import registry as _registry

    if "binpick/BinPick-v0" not in _registry:
        _register(id="binpick/BinPick-v0", entry_point="binpick.envs.gym:BinPickEnv")
