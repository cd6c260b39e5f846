"""A kinematic world engine: the same arena and robot specs as the pybullet engine, with
no physics engine at all (registered in :data:`snn_rat.worlds.WORLDS` as ``"kinematic"``).

The robot is a unicycle driven by its wheel speeds; the wall stops it; the LiDAR and the
camera are cast against the round wall analytically; the IMU reads the ramps of the road
bumpers as the vertical acceleration of the base.  It is fast, needs nothing beyond numpy,
and shows that the closed loop, the circuit and the controller know no engine: a run
with ``world = "kinematic"`` learns from its bumps as a pybullet run does, with other
numbers (:mod:`.world` says what it models and what it leaves out).
"""

from .world import KinematicWorld, make_world

__all__ = ["KinematicWorld", "make_world"]
