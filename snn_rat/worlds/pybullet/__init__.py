"""The pybullet world: bodies, sensors, and the separate-process world.

Lazy exports, so that ``snn_rat.worlds.pybullet.spec`` (pure data) loads without pybullet.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "World": ".world", "RemoteWorld": ".remote", "make_world": ".factory",
    "ArenaSpec": ".spec", "RobotSpec": ".spec", "load_arena": ".spec", "load_robot": ".spec",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
