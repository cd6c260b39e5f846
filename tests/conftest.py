"""Shared fixtures: real pybullet worlds in DIRECT mode with the bundled arena and robot."""

import math

import pytest

from snn_rat.world.spec import load_arena, load_robot


@pytest.fixture(scope="session")
def robot():
    return load_robot("rat_bot")


@pytest.fixture
def make_world(robot):
    """Build a World from the bundled files plus overrides; closes it afterwards."""
    from snn_rat.world.world import World

    worlds = []

    def make(*overrides):
        w = World(load_arena("open_field", overrides), robot[0], urdf=robot[1])
        worlds.append(w)
        return w

    yield make
    for w in worlds:
        w.close()


def drive(world, left, right, seconds):
    """Step ``world`` with constant wheel speeds; returns the observations."""
    n = int(round(seconds / world.control_period_s))
    return [world.step(left, right) for _ in range(n)]


def pose(x, y, yaw_deg):
    from snn_rat.world.sensors import Pose

    return Pose(x, y, math.radians(yaw_deg))
