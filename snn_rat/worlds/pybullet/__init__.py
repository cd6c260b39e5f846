"""The pybullet world engine: bodies, sensors, and the separate-process world, built from
the engine-free specs of :mod:`snn_rat.worlds.spec`; registered in
:data:`snn_rat.worlds.WORLDS` as ``"pybullet"`` (its factory: :func:`.factory.make_world`).

Lazy exports, so that importing this package does not load pybullet.
"""

from __future__ import annotations

import importlib

_EXPORTS = {"World": ".world", "RemoteWorld": ".remote", "make_world": ".factory"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
