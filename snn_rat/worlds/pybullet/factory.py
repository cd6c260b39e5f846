"""Make the pybullet world a run asks for: in this process or in its own."""

from __future__ import annotations

from pathlib import Path

from ..spec import ArenaSpec, RobotSpec


def make_world(arena: ArenaSpec, robot: RobotSpec, urdf: Path, *, parallel: bool = True, gui: bool = False):
    """A :class:`~.remote.RemoteWorld` (``parallel``, the default) or an in-process
    :class:`~.world.World`; both follow the World protocol."""
    if parallel:
        from .remote import RemoteWorld

        return RemoteWorld(arena, robot, urdf, gui=gui)
    from .world import World

    return World(arena, robot, urdf=urdf, gui=gui)
