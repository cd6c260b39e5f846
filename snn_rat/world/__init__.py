"""The simulated world: pybullet arena, robot and sensors; OpenCV colour detection.

Imports are lazy so that ``import snn_rat.world.spec`` (pure data) does not load pybullet.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "World": ".world", "Observation": ".world",
    "ArenaSpec": ".spec", "RobotSpec": ".spec", "load_arena": ".spec", "load_robot": ".spec",
    "detect_colors": ".color", "color_mask": ".color", "vibration": ".sensors", "Pose": ".sensors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
