"""Build the arena and load the robot into a pybullet client.

The floor's top surface is the plane z = 0.  The wall is ``segments`` boxes whose inner
faces form a regular polygon with apothem ``radius_m``: its largest deviation from the
circle is ``radius_m * (1 / cos(pi / segments) - 1)`` (1.2 mm for 72 segments of a 1.3 m
radius).  Each bumper bar is a trapezoidal prism (a convex hull) standing on the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from ..spec import COLORS_RGBA, ArenaSpec, RobotSpec


@dataclass
class ArenaBodies:
    """pybullet body ids of the arena, by role."""

    floor: int
    walls: list[int]
    wall_colors: list[str]
    bumpers: list[int] = field(default_factory=list)
    faces: dict[str, int] = field(default_factory=dict)  # colour -> the body drawing the wall's faces of that colour


@dataclass
class RobotBody:
    """The robot's body id with link and joint indices looked up by URDF name."""

    body: int
    links: dict[str, int]
    joints: dict[str, int]

    def link(self, name: str) -> int:
        try:
            return self.links[name]
        except KeyError:
            raise KeyError(f"robot has no link {name!r}; links: {sorted(self.links)}") from None

    def joint(self, name: str) -> int:
        try:
            return self.joints[name]
        except KeyError:
            raise KeyError(f"robot has no joint {name!r}; joints: {sorted(self.joints)}") from None


def build_arena(client, arena: ArenaSpec, bumpers: bool) -> ArenaBodies:
    """Create floor, wall segments and (if ``bumpers``) the bumper bars.  The camera sees
    the wall's inner faces painted piece by piece (:func:`wall_pieces`: a banded arc
    paints half a segment's height); the boxes the LiDAR and the robot meet are the same
    whatever the paint."""
    half = arena.radius_m + arena.wall_thickness_m + 0.5
    floor_col = client.createCollisionShape(pb.GEOM_BOX, halfExtents=[half, half, 0.05])
    floor_vis = client.createVisualShape(pb.GEOM_BOX, halfExtents=[half, half, 0.05],
                                         rgbaColor=COLORS_RGBA[arena.floor_color])
    floor = client.createMultiBody(0, floor_col, floor_vis, basePosition=[0, 0, -0.05])
    client.changeDynamics(floor, -1, lateralFriction=arena.floor_friction)

    n = arena.segments
    t, h = arena.wall_thickness_m, arena.wall_height_m
    half_len = (arena.radius_m + t) * math.tan(math.pi / n)  # outer faces meet: no gaps
    extents = [t / 2, half_len, h / 2]
    wall_col = client.createCollisionShape(pb.GEOM_BOX, halfExtents=extents)
    # The boxes collide (physics, LiDAR) but are drawn transparent; what the camera sees is
    # one mesh per colour of the wall's inner faces: 2 triangles a segment instead of 12,
    # which halves the cost of a camera frame.
    hidden = client.createVisualShape(pb.GEOM_BOX, halfExtents=extents, rgbaColor=[1, 1, 1, 0])
    walls = []
    for k in range(n):
        beta = (k + 0.5) * 2 * math.pi / n
        r = arena.radius_m + t / 2
        body = client.createMultiBody(
            0, wall_col, hidden,
            basePosition=[r * math.cos(beta), r * math.sin(beta), h / 2],
            baseOrientation=client.getQuaternionFromEuler([0, 0, beta]))
        walls.append(body)
    faces = {}
    pieces = wall_pieces(arena)
    for color in dict.fromkeys(c for c, _, _, _ in pieces):
        verts, tris, normals = wall_mesh(arena, [(k, z0, z1) for c, k, z0, z1 in pieces if c == color])
        vis = client.createVisualShape(pb.GEOM_MESH, vertices=verts, indices=tris, normals=normals,
                                       rgbaColor=COLORS_RGBA[color])
        faces[color] = client.createMultiBody(0, -1, vis)
    bodies = ArenaBodies(floor=floor, walls=walls, wall_colors=arena.segment_colors(), faces=faces)
    if bumpers:
        bodies.bumpers = add_bumpers(client, arena)
    return bodies


def hide_cues(client, arena: ArenaSpec, bodies: ArenaBodies) -> None:
    """Paint every coloured arc in the wall's own colour, as when the lights over the cue
    cards go out: the camera sees a plain wall from the next frame on (the LiDAR never saw
    colour)."""
    for color, body in bodies.faces.items():
        if color != arena.wall_color:
            client.changeVisualShape(body, -1, rgbaColor=COLORS_RGBA[arena.wall_color])


def wall_pieces(arena: ArenaSpec) -> list[tuple[str, int, float, float]]:
    """The painted pieces of the wall's inner faces, ``(colour, segment, z0, z1)`` (m): a
    segment's whole height where its two halves have one colour, else its lower and its
    upper half apart (:meth:`ArenaSpec.segment_bands`)."""
    h = arena.wall_height_m
    out = []
    for k, (lower, upper) in enumerate(arena.segment_bands()):
        if lower == upper:
            out.append((lower, k, 0.0, h))
        else:
            out += [(lower, k, 0.0, h / 2), (upper, k, h / 2, h)]
    return out


def wall_mesh(arena: ArenaSpec, pieces: list[tuple[int, float, float]]):
    """Inner faces of the given pieces of wall, ``(segment, z0, z1)``: vertices, triangle
    indices (facing the centre) and inward normals."""
    n = arena.segments
    rho = arena.radius_m / math.cos(math.pi / n)  # polygon corner radius for apothem radius_m
    verts, tris, normals = [], [], []
    for k, z0, z1 in pieces:
        a0, a1 = k * 2 * math.pi / n, (k + 1) * 2 * math.pi / n
        mid = (a0 + a1) / 2
        base = len(verts)
        for a, z in ((a0, z0), (a1, z0), (a1, z1), (a0, z1)):
            verts.append((rho * math.cos(a), rho * math.sin(a), z))
            normals.append((-math.cos(mid), -math.sin(mid), 0.0))
        tris += [base, base + 2, base + 1, base, base + 3, base + 2]
    return verts, tris, normals


def bumper_mesh(width: float, top_width: float, length: float, height: float):
    """Vertices and triangle indices of a trapezoidal bar (x across, y along, z up)."""
    verts = []
    for y in (-length / 2, length / 2):
        verts += [(-width / 2, y, 0.0), (width / 2, y, 0.0),
                  (top_width / 2, y, height), (-top_width / 2, y, height)]
    # faces of the prism: two trapezoid ends and four side quads, as triangles
    quads = [(0, 1, 2, 3), (7, 6, 5, 4), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
    tris = []
    for a, b, c, d in quads:
        tris += [a, b, c, a, c, d]
    return verts, tris


def add_bumpers(client, arena: ArenaSpec) -> list[int]:
    """Create every bar of every bumper field; returns their body ids."""
    ids = []
    for bf in arena.bumpers:
        verts, tris = bumper_mesh(bf.width_m, bf.top_width_m, bf.length_m, bf.height_m)
        col = client.createCollisionShape(pb.GEOM_MESH, vertices=verts)
        vis = client.createVisualShape(pb.GEOM_MESH, vertices=verts, indices=tris,
                                       rgbaColor=COLORS_RGBA["yellow"])
        for x, y, yaw in bf.bars():
            body = client.createMultiBody(0, col, vis, basePosition=[x, y, 0.0],
                                          baseOrientation=client.getQuaternionFromEuler([0, 0, yaw]))
            client.changeDynamics(body, -1, lateralFriction=arena.floor_friction)
            ids.append(body)
    return ids


def load_robot_body(client, urdf: Path, robot: RobotSpec, x: float, y: float, yaw: float) -> RobotBody:
    """Load the URDF with its base on the floor at pose (x, y, yaw) and set up its wheels."""
    body = client.loadURDF(str(urdf), basePosition=[x, y, robot.wheel_radius_m],
                           baseOrientation=client.getQuaternionFromEuler([0, 0, yaw]))
    links = {client.getBodyInfo(body)[0].decode(): -1}
    joints = {}
    for j in range(client.getNumJoints(body)):
        info = client.getJointInfo(body, j)
        joints[info[1].decode()] = j
        links[info[12].decode()] = j
    rb = RobotBody(body=body, links=links, joints=joints)
    for name in (robot.left_wheel_joint, robot.right_wheel_joint):
        j = rb.joint(name)
        client.changeDynamics(body, j, lateralFriction=robot.wheel_friction,
                              rollingFriction=0.0, spinningFriction=0.0)
        client.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, targetVelocity=0.0,
                                     force=robot.max_wheel_torque_nm)
    # a ball caster rolls freely in every direction: model it as frictionless
    client.changeDynamics(body, rb.link(robot.caster_link), lateralFriction=0.0,
                          rollingFriction=0.0, spinningFriction=0.0)
    for name in (robot.lidar.link, robot.camera.link, robot.imu.link):
        rb.link(name)  # fail early, naming the link, if the URDF lacks a sensor mount
    return rb


def link_pose(client, body: int, link: int) -> tuple[np.ndarray, np.ndarray]:
    """World position and 3x3 rotation matrix of a link's URDF frame."""
    if link == -1:
        # pybullet reports the base's centre of mass; step back to the URDF frame
        pos, orn = client.getBasePositionAndOrientation(body)
        rot = np.array(client.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)
        local_com = np.array(client.getDynamicsInfo(body, -1)[3], dtype=float)
        return np.array(pos, dtype=float) - rot @ local_com, rot
    state = client.getLinkState(body, link, computeForwardKinematics=1)
    rot = np.array(client.getMatrixFromQuaternion(state[5]), dtype=float).reshape(3, 3)
    return np.array(state[4], dtype=float), rot
