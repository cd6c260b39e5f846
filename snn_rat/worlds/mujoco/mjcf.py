"""The arena and the robot as one MJCF model, generated from the engine-free specs.

The arena (:class:`~snn_rat.worlds.arena.ArenaSpec`) becomes, as in the pybullet engine, a
floor whose top is the plane z = 0, ``segments`` wall boxes whose inner faces form a
regular polygon of apothem ``radius_m`` (largest deviation from the circle
``radius_m (1 / cos(pi / segments) - 1)``, 1.2 mm at the defaults) and, where the reset
asks for them, the bumper bars as convex meshes (trapezoidal prisms) standing on the floor.

The robot is translated from its URDF (the same file the pybullet engine loads): every
link becomes a body at its joint's origin (URDF ``rpy`` = MJCF ``euler`` with the extrinsic
sequence ``xyz``), ``continuous`` and ``revolute`` joints become hinges, ``fixed`` joints
weld the child to its parent, each link keeps its URDF inertial and its collision shapes
(box, cylinder, sphere) and gets a site of its own name, so the sensor links keep their
frames.  The root link gets a free joint.  MuJoCo's own URDF reader is not used: it fixes
the root to the world, fuses the fixed sensor links into their parent (so their frames
are lost) and has no place for the motors, the frictions and the contact settings the
spec gives.  The spec adds what a URDF cannot say: a velocity motor on each wheel joint
(gain :data:`MOTOR_GAIN_NMS`, torque clipped to ``max_wheel_torque_nm``), the wheels'
friction, and a frictionless ball caster (its contacts take the caster's ``condim = 1``
by priority, as a ball caster rolls in every direction).

Each bar is two geoms: its convex mesh, which collides (group :data:`GROUP_BARS`, seen by
neither the sensors nor the viewer), and a box of the same height, length and cross-section
area (width ``(width_m + top_width_m) / 2``), which does not collide and is what the LiDAR
and the camera see (group :data:`GROUP_BAR_LOOKS`): a ray against a mesh costs several
times a ray against a box, and the bars are yellow, a colour no input reads, so the camera
needs only where they hide the floor and the wall.  The sensors cast rays at the groups of
:data:`RAY_GROUPS` only, so they never see the robot itself; MuJoCo's viewer shows groups
0-2 by default.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from ...core.config import ConfigError
from ..spec import COLORS_RGBA, ArenaSpec, RobotSpec

# Velocity motor: torque = MOTOR_GAIN_NMS * (target - wheel rate), clipped to the spec's
# max_wheel_torque_nm, driving a wheel whose hinge carries the gearbox's reflected rotor
# inertia WHEEL_ARMATURE_KGM2 (a small geared motor: rotor ~1e-6 kg m^2 times a 1:30 ratio
# squared).  Without that inertia the 64e-6 kg m^2 wheel makes the clipped servo ring at
# 5 ms steps (the wheels hop, 12 m/s^2 of vibration on flat floor); with it the wheels
# follow the ramp within 5 mm/s and accelerating reads about the ramp's 1 m/s^2.
MOTOR_GAIN_NMS = 0.5
WHEEL_ARMATURE_KGM2 = 1e-3
GROUP_ARENA, GROUP_BAR_LOOKS, GROUP_ROBOT, GROUP_BARS = 0, 1, 2, 3
RAY_GROUPS = (GROUP_ARENA, GROUP_BAR_LOOKS)


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _rgba(color: str) -> str:
    return _f(*COLORS_RGBA[color])


def bar_vertices(width: float, top_width: float, length: float, height: float) -> list[tuple[float, float, float]]:
    """The 8 corners of a trapezoidal bar (x across, y along, z up), m."""
    verts = []
    for y in (-length / 2, length / 2):
        verts += [(-width / 2, y, 0.0), (width / 2, y, 0.0), (top_width / 2, y, height), (-top_width / 2, y, height)]
    return verts


def _arena(world: ET.Element, asset: ET.Element, arena: ArenaSpec, bumpers: bool, colors: list[str]) -> None:
    """Floor, wall boxes (segment k spans bearings [k, k+1] 2 pi / segments) and bars
    (each its colliding mesh and the box the sensors see).  In an arena with banded arcs
    (:meth:`ArenaSpec.banded`) each segment is two stacked boxes of half the wall's height,
    ``wall<k>`` below ``wall<k>_upper``, so that the camera's rays read each half's colour;
    their inner faces are the one-box wall's, so the LiDAR's ranges are the same."""
    half = arena.radius_m + arena.wall_thickness_m + 0.5
    ET.SubElement(world, "geom", name="floor", type="plane", size=_f(half, half, 0.05), pos="0 0 0",
                  rgba=_rgba(arena.floor_color), friction=_f(arena.floor_friction, 0, 0), group=str(GROUP_ARENA))
    n, t, h = arena.segments, arena.wall_thickness_m, arena.wall_height_m
    half_len = (arena.radius_m + t) * math.tan(math.pi / n)  # outer faces meet: no gaps
    r = arena.radius_m + t / 2
    bands = arena.segment_bands() if arena.banded() else None
    for k in range(n):
        beta = (k + 0.5) * 2 * math.pi / n
        x, y = r * math.cos(beta), r * math.sin(beta)
        if bands is None:
            ET.SubElement(world, "geom", name=f"wall{k}", type="box", size=_f(t / 2, half_len, h / 2),
                          pos=_f(x, y, h / 2), euler=_f(0, 0, beta), rgba=_rgba(colors[k]), group=str(GROUP_ARENA))
            continue
        for name, z, color in ((f"wall{k}", h / 4, bands[k][0]), (f"wall{k}_upper", 3 * h / 4, bands[k][1])):
            ET.SubElement(world, "geom", name=name, type="box", size=_f(t / 2, half_len, h / 4),
                          pos=_f(x, y, z), euler=_f(0, 0, beta), rgba=_rgba(color), group=str(GROUP_ARENA))
    if not bumpers:
        return
    for i, bf in enumerate(arena.bumpers):
        verts = bar_vertices(bf.width_m, bf.top_width_m, bf.length_m, bf.height_m)
        ET.SubElement(asset, "mesh", name=f"bar{i}", vertex=" ".join(_f(*v) for v in verts))
        look = _f((bf.width_m + bf.top_width_m) / 4, bf.length_m / 2, bf.height_m / 2)
        for j, (x, y, yaw) in enumerate(bf.bars()):
            ET.SubElement(world, "geom", name=f"bar{i}_{j}", type="mesh", mesh=f"bar{i}", pos=_f(x, y, 0.0),
                          euler=_f(0, 0, yaw), rgba=_rgba("yellow"), friction=_f(arena.floor_friction, 0, 0),
                          group=str(GROUP_BARS))
            ET.SubElement(world, "geom", name=f"look{i}_{j}", type="box", size=look, pos=_f(x, y, bf.height_m / 2),
                          euler=_f(0, 0, yaw), rgba=_rgba("yellow"), contype="0", conaffinity="0",
                          group=str(GROUP_BAR_LOOKS))


# --------------------------------------------------------------------------- the URDF


def _floats(el: ET.Element | None, key: str, default: str, urdf: Path, n: int = 3) -> tuple[float, ...]:
    raw = default if el is None else el.get(key, default)
    try:
        out = tuple(float(v) for v in raw.split())
    except ValueError:
        out = ()
    if len(out) != n:
        raise ConfigError(str(urdf), key, f"must be {n} numbers (got {raw!r})")
    return out


def _geom(body: ET.Element, col: ET.Element, urdf: Path, name: str, extra: dict) -> None:
    """One URDF collision shape as an MJCF geom of the robot's group."""
    origin = col.find("origin")
    attrs = dict(pos=_f(*_floats(origin, "xyz", "0 0 0", urdf)), euler=_f(*_floats(origin, "rpy", "0 0 0", urdf)),
                 group=str(GROUP_ROBOT), rgba="0.15 0.35 0.75 1", **extra)
    shape = col.find("geometry")
    shape = shape[0] if shape is not None and len(shape) else None
    if shape is None or shape.tag not in ("box", "cylinder", "sphere"):
        tag = None if shape is None else shape.tag
        raise ConfigError(str(urdf), f"link {name!r} collision",
                          f"needs a box, cylinder or sphere for the MuJoCo world (got {tag!r})")
    if shape.tag == "box":
        attrs["size"] = _f(*(v / 2 for v in _floats(shape, "size", "", urdf)))
    elif shape.tag == "cylinder":
        attrs["size"] = _f(float(shape.get("radius")), float(shape.get("length")) / 2)
    else:
        attrs["size"] = _f(float(shape.get("radius")))
    ET.SubElement(body, "geom", type=shape.tag, **attrs)


def _link_body(parent: ET.Element, link: ET.Element, joint: ET.Element | None, urdf: Path, extra: dict,
               armature: float = 0.0) -> ET.Element:
    """The body of ``link`` under ``parent``: placed at ``joint``'s origin, its hinge (with
    ``armature``, kg m^2), its inertial, its collision geoms (with ``extra`` attributes)
    and its site."""
    name = link.get("name")
    origin = None if joint is None else joint.find("origin")
    body = ET.SubElement(parent, "body", name=name, pos=_f(*_floats(origin, "xyz", "0 0 0", urdf)),
                         euler=_f(*_floats(origin, "rpy", "0 0 0", urdf)))
    if joint is None:
        ET.SubElement(body, "freejoint", name="root")
    elif joint.get("type") in ("continuous", "revolute"):
        ET.SubElement(body, "joint", name=joint.get("name"), type="hinge",
                      axis=_f(*_floats(joint.find("axis"), "xyz", "1 0 0", urdf)), armature=_f(armature))
    elif joint.get("type") != "fixed":
        raise ConfigError(str(urdf), f"joint {joint.get('name')!r}",
                          f"type must be continuous, revolute or fixed (got {joint.get('type')!r})")
    inertial = link.find("inertial")
    if inertial is not None:
        i = inertial.find("inertia")
        full = [float(i.get(k, "0")) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
        ET.SubElement(body, "inertial", pos=_f(*_floats(inertial.find("origin"), "xyz", "0 0 0", urdf)),
                      mass=_f(float(inertial.find("mass").get("value"))), fullinertia=_f(*full))
    for col in link.findall("collision"):
        _geom(body, col, urdf, name, extra)
    ET.SubElement(body, "site", name=name, pos="0 0 0")
    return body


def _robot(world: ET.Element, urdf: Path, robot: RobotSpec) -> None:
    """Every link of the URDF as nested bodies under ``world``, root first."""
    root = ET.parse(urdf).getroot()
    links = {lk.get("name"): lk for lk in root.iter("link")}
    children: dict[str, list[ET.Element]] = {}
    for j in root.iter("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    child_links = {j.find("child").get("link") for j in root.iter("joint")}
    roots = [n for n in links if n not in child_links]
    if len(roots) != 1:
        raise ConfigError(str(urdf), "link", f"needs exactly one root link (got {roots})")
    wheels = {}
    for key in ("left_wheel_joint", "right_wheel_joint"):
        j = next((j for j in root.iter("joint") if j.get("name") == getattr(robot, key)), None)
        if j is None:
            raise ConfigError(str(urdf), f"robot.{key}", f"names no joint of the URDF ({getattr(robot, key)!r})")
        wheels[j.find("child").get("link")] = key
    if robot.caster_link not in links:
        raise ConfigError(str(urdf), "robot.caster_link", f"names no link of the URDF ({robot.caster_link!r})")
    wheel = dict(friction=_f(robot.wheel_friction, 0, 0))
    caster = dict(friction="0 0 0", condim="1", priority="1")

    def add(parent: ET.Element, name: str, joint: ET.Element | None) -> None:
        extra = wheel if name in wheels else caster if name == robot.caster_link else dict(friction="0.5 0 0")
        body = _link_body(parent, links[name], joint, urdf, extra, WHEEL_ARMATURE_KGM2 if name in wheels else 0.0)
        for j in children.get(name, []):
            add(body, j.find("child").get("link"), j)

    add(world, roots[0], None)


def build_mjcf(arena: ArenaSpec, robot: RobotSpec, urdf: Path, bumpers: bool, colors: list[str]) -> str:
    """The MJCF text of ``arena`` (with its bars if ``bumpers``; wall segment ``k`` painted
    ``colors[k]``) and the robot of ``urdf`` with its root at the origin (the world sets
    its pose), under the spec's time step, gravity and solver iterations."""
    p = robot.physics
    mj = ET.Element("mujoco", model=f"{arena.name}+{Path(urdf).stem}")
    ET.SubElement(mj, "compiler", angle="radian", eulerseq="xyz", autolimits="true")
    ET.SubElement(mj, "option", timestep=_f(p.step_s), gravity=_f(0, 0, -p.gravity_m_s2),
                  iterations=str(p.solver_iterations), integrator="implicitfast")
    visual = ET.SubElement(mj, "visual")
    ET.SubElement(visual, "global", offwidth=str(robot.camera.width_px), offheight=str(robot.camera.height_px))
    asset = ET.SubElement(mj, "asset")
    world = ET.SubElement(mj, "worldbody")
    ET.SubElement(world, "light", directional="true", pos="0 0 3", dir="0 0 -1")
    _arena(world, asset, arena, bumpers, colors)
    _robot(world, Path(urdf), robot)
    act = ET.SubElement(mj, "actuator")
    for key in ("left_wheel_joint", "right_wheel_joint"):
        t = robot.max_wheel_torque_nm
        ET.SubElement(act, "velocity", name=key, joint=getattr(robot, key), kv=_f(MOTOR_GAIN_NMS),
                      forcerange=_f(-t, t))
    return ET.tostring(mj, encoding="unicode")
