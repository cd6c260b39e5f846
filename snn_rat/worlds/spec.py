"""What the world is, as data: the arena and the robot with its sensors.

Engine-free dataclasses, which every world engine turns into its own bodies (no engine is
imported here): the arena is :mod:`snn_rat.worlds.arena` (its frame too), the robot and
its sensors :mod:`snn_rat.worlds.robot`, and every name of the two is importable from
here.  :func:`load_arena` and :func:`load_robot` read the TOML files in ``sim/`` strictly
(see :mod:`snn_rat.core.config`); :func:`link_offset_m` reads a link's place from the
robot's URDF.  Lengths are in metres, angles in the files in degrees (``*_deg``), times in
seconds, speeds in m/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from ..core.config import ConfigError
from ..core.resources import load_spec
from .arena import COLORS_RGBA, ZONES, ArenaSpec, BumperField, RedZone, Start, WallArc, zone_frame
from .robot import CameraSpec, ImuSpec, LidarSpec, OdometrySpec, PhysicsSpec, RobotSpec


def load_arena(name: str | Path = "open_field", overrides: Iterable[str] = ()) -> ArenaSpec:
    """Load an arena file (a path, or a name in ``sim/arenas``), with ``arena.*`` overrides."""
    return load_spec(ArenaSpec, name, "sim/arenas", "arena", overrides)[0]


def load_robot(name: str | Path = "rat_bot", overrides: Iterable[str] = ()) -> tuple[RobotSpec, Path]:
    """Load a robot file (a path, or a name in ``sim/robots``), with ``robot.*`` overrides.

    Returns the spec and the path of its URDF (resolved next to the robot file).
    """
    spec, path = load_spec(RobotSpec, name, "sim/robots", "robot", overrides)
    urdf = (path.parent / spec.urdf).resolve()
    if not urdf.is_file():
        raise ConfigError(str(path), "robot.urdf", f"names a file that does not exist: {urdf}")
    return spec, urdf


def link_offset_m(urdf: str | Path, link: str) -> tuple[float, float, float]:
    """Position (m) of ``link`` in the base frame: the sum of the fixed joints' origins from
    the base to it, read from the URDF (rotations of the chain are not applied: the
    sensors of the bundled robots sit on unrotated joints)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(urdf).getroot()
    parent = {j.find("child").get("link"): j for j in root.iter("joint")}
    if link not in parent and link not in {lk.get("name") for lk in root.iter("link")}:
        raise ConfigError(str(urdf), "link", f"no link named {link!r}")
    total = np.zeros(3)
    while link in parent:
        joint = parent[link]
        origin = joint.find("origin")
        if origin is not None:
            total += np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        link = joint.find("parent").get("link")
    return tuple(float(v) for v in total)


__all__ = [
    "ArenaSpec", "BumperField", "WallArc", "Start", "RedZone", "ZONES", "zone_frame", "RobotSpec", "PhysicsSpec",
    "LidarSpec", "CameraSpec", "ImuSpec", "OdometrySpec", "COLORS_RGBA", "load_arena", "load_robot",
    "link_offset_m", "ConfigError",
]
