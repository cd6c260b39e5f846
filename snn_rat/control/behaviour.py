"""What the robot does with its motion neuron's spikes, and how it explores between them.

Pure functions over a small state record; the randomness comes from a generator passed
in (seeded per phase).  Wheel speeds from forward speed ``v`` (m/s) and turn rate
``omega`` (rad/s, counter-clockwise): ``left = v - omega b / 2``, ``right = v + omega b / 2``
with ``b`` the wheel separation.

- **explore**: a rat-like smooth random walk: cruise speed, turn rate an
  Ornstein-Uhlenbeck process (exact discretisation, std ``turn_std_rad_s``, time constant
  ``tau_turn_s``); near a wall (the LiDAR's nearest return in the front sector closer than
  ``wall_distance_m``) it slows and steers towards the more open side.
- **avoid**: ``trigger_spikes`` motion spikes in one tick start an avoidance, whose cause
  (``vibration``, ``color``, ``place`` or ``other``) the caller names from the tick's input
  (:func:`snn_rat.control.avoidance.attribute`).  After a bump (and an avoidance of any
  cause listed in ``backup_causes``, ``["vibration"]`` by default) the robot first backs
  off for ``backup_s``; then it turns on the spot, away from the colour's bearing if it
  sees the colour (else in a random direction), by an angle drawn from ``turn_deg``
  (``place_turn_deg`` when place memory caused it, ``turn_deg`` when that is unset: a
  place neuron says where, not which way, and ``[175, 180]`` turns the robot back the way
  it came).  With ``place_turn = "away_from_memory"`` a place-caused avoidance turns the
  robot instead to face away from the centre of its place memory (the place fields'
  centres weighted by their weights onto the motion neuron, at the bearing ``b`` the
  controller reads off the pose estimate: a turn by ``b + pi`` wrapped to ``(-pi, pi]``),
  and backs it off first only when that centre lies ahead (``|b| < 90 deg``): a robot
  already heading away from what it remembers goes on.  A turn lasts whole ticks at
  ``turn_rate_rad_s``; one shorter than half a tick is none.  Then the robot drives
  straight for ``escape_s`` before exploring again.  Motion
  spikes during an avoidance do not start another one.  A wall closer than
  ``wall_distance_m`` ahead during the escape ends it (``escape_at_wall = "explore"``),
  or steers it off the wall as exploring does while it runs its full ``escape_s``
  (``"follow"``: near a wall a robot whose escape was cut short is still where the motion
  neuron fires, and a place memory that turns it back at every new onset would turn it
  to and fro on the spot).
- **orient**: while the robot does not know where it is (a random start, the pose
  estimate lost: :mod:`snn_rat.perception.localisation`) it turns on the spot at
  ``orient_rate_rad_s``, as a rat placed in an arena looks around, until the landmarks
  place it; an avoidance still takes precedence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.angles import wrap_angle

MODES = ("explore", "backup", "turn", "escape", "orient")
ESCAPE_AT_WALL = ("explore", "follow")
PLACE_TURNS = ("back", "away_from_memory")
AVOIDANCE_CAUSES = ("vibration", "color", "place", "other")  # the causes attribute() names


def check_causes(check, key: str, causes) -> None:
    """``causes`` (a config list under ``key``) must name causes among :data:`AVOIDANCE_CAUSES`."""
    check.that(all(c in AVOIDANCE_CAUSES for c in causes), key,
               f"must name causes among {list(AVOIDANCE_CAUSES)} (got {list(causes)})")


@dataclass(frozen=True)
class BehaviourSpec:
    """The experiment's ``[behaviour]`` table.  The cruise speed is the robot's
    (``robot.cruise_speed_m_s``, checked against its wheels' top speed), passed to
    :func:`step`, not a key here."""

    turn_std_rad_s: float = 0.8
    tau_turn_s: float = 1.0
    wall_distance_m: float = 0.4
    wall_sector_deg: float = 50.0
    wall_turn_rad_s: float = 2.5
    trigger_spikes: int = 1
    backup_s: float = 0.4
    backup_causes: tuple[str, ...] = ("vibration",)
    backup_speed_m_s: float = 0.15
    turn_rate_rad_s: float = 2.5
    turn_deg: tuple[float, float] = (120.0, 180.0)
    place_turn_deg: tuple[float, float] | None = None  # None: turn_deg
    place_turn: str = "back"  # or "away_from_memory"
    escape_s: float = 1.5
    escape_at_wall: str = "explore"  # or "follow"
    orient_rate_rad_s: float = 1.2

    def validate(self, check) -> None:
        check.positive(self, "tau_turn_s", "wall_distance_m", "wall_sector_deg",
                       "turn_rate_rad_s", "trigger_spikes", "orient_rate_rad_s")
        check.non_negative(self, "turn_std_rad_s", "backup_s", "backup_speed_m_s", "escape_s", "wall_turn_rad_s")
        check_causes(check, "backup_causes", self.backup_causes)
        check.that(self.escape_at_wall in ESCAPE_AT_WALL, "escape_at_wall",
                   f"must be one of {list(ESCAPE_AT_WALL)} (got {self.escape_at_wall!r})")
        check.that(self.place_turn in PLACE_TURNS, "place_turn",
                   f"must be one of {list(PLACE_TURNS)} (got {self.place_turn!r})")
        for key in ("turn_deg", "place_turn_deg"):
            lo_hi = getattr(self, key)
            if lo_hi is not None:
                check.that(len(lo_hi) == 2 and 0 < lo_hi[0] <= lo_hi[1] <= 360, key,
                           f"must be [min, max] with 0 < min <= max <= 360 (got {list(lo_hi)})")


@dataclass(frozen=True)
class BehaviourState:
    mode: str = "explore"
    time_left_s: float = 0.0
    turn_sign: float = 1.0
    omega: float = 0.0  # the exploration's OU turn rate (rad/s)
    turn_s: float = 0.0  # how long the coming turn lasts (s)


@dataclass(frozen=True)
class Avoidance:
    """An avoidance onset: its cause and the spike counts that started it."""

    cause: str
    motion_spikes: int


def step(state: BehaviourState, motion_spikes: float, cause: str, color_bearing: float, wall: tuple[float, float], dt_s: float,
         spec: BehaviourSpec, rng: np.random.Generator,
         cruise_m_s: float, orient: bool = False,
         respond_to: tuple[str, ...] | None = None,
         memory_bearing: float = math.nan) -> tuple[BehaviourState, float, float, Avoidance | None]:
    """One control tick: returns the new state, forward speed (m/s), turn rate (rad/s) and
    the avoidance that started this tick, if any (``cause`` names it).  ``wall`` is
    :func:`snn_rat.perception.lidar.wall_steer` of the tick's LiDAR scan; ``cruise_m_s``
    the robot's cruise speed; ``orient``: the robot does not know where it is;
    ``respond_to``: the causes whose motion spikes start an avoidance (``None``: every
    cause; the others' spikes are ignored, as a phase whose bumps must come whatever the
    robot has learned asks: ``respond_to = ["vibration"]``); ``memory_bearing``: the
    bearing (rad, counter-clockwise from the heading) of the place memory's centre, NaN
    when unknown (then a place-caused turn is ``place_turn_deg``'s)."""
    nearest, side = wall
    event = None
    if (state.mode in ("explore", "orient") and motion_spikes >= spec.trigger_spikes
            and (respond_to is None or cause in respond_to)):
        event = Avoidance(cause, int(motion_spikes))
        state = _start_avoidance(cause, color_bearing, memory_bearing, dt_s, spec, rng)
    return (*_go_on(state, nearest, side, dt_s, spec, rng, cruise_m_s, orient), event)


def motor_step(state: BehaviourState, motor_spikes: int, backup: bool, side: float, wall: tuple[float, float],
               dt_s: float, spec: BehaviourSpec, rng: np.random.Generator, cruise_m_s: float,
               orient: bool = False) -> tuple[BehaviourState, float, float, bool]:
    """One control tick of a circuit that decides (:mod:`snn_rat.control.motor`):
    ``motor_spikes``, the motor neurons' spikes of the tick, start an avoidance (at least
    ``trigger_spikes`` while exploring) that backs up first when ``backup`` (an escape
    neuron fired) and turns towards ``side`` (+1 left, -1 right, 0 a random side) by an
    angle drawn from ``turn_deg``.  Returns the new state, forward speed (m/s), turn rate
    (rad/s) and whether an avoidance started."""
    nearest, wall_side = wall
    started = state.mode in ("explore", "orient") and motor_spikes >= spec.trigger_spikes
    if started:
        sign = side if side else (1.0 if rng.random() < 0.5 else -1.0)
        turn_s = math.radians(rng.uniform(*spec.turn_deg)) / spec.turn_rate_rad_s
        state = (BehaviourState("backup", spec.backup_s, sign, 0.0, turn_s) if backup and spec.backup_s > 0
                 else _turn(turn_s, sign, spec, dt_s))
    return (*_go_on(state, nearest, wall_side, dt_s, spec, rng, cruise_m_s, orient), started)


def _go_on(state: BehaviourState, nearest: float, side: float, dt_s: float, spec: BehaviourSpec,
           rng: np.random.Generator, cruise_m_s: float, orient: bool) -> tuple[BehaviourState, float, float]:
    """The tick after any new avoidance has started: the manoeuvre under way, the orienting
    turn on the spot, or exploring (an Ornstein-Uhlenbeck turn rate, exactly discretised,
    with the wall reflex)."""
    if state.mode in ("backup", "turn", "escape"):
        return _manoeuvre(state, nearest, side, dt_s, spec, cruise_m_s)
    if orient:
        return BehaviourState("orient", 0.0, state.turn_sign, 0.0), 0.0, spec.orient_rate_rad_s
    a = math.exp(-dt_s / spec.tau_turn_s)
    omega = state.omega * a + spec.turn_std_rad_s * math.sqrt(1 - a * a) * float(rng.standard_normal())
    v, w = _explore(omega, nearest, side, spec, cruise_m_s)
    return BehaviourState("explore", 0.0, state.turn_sign, omega), v, w


def _start_avoidance(cause: str, color_bearing: float, memory_bearing: float, dt_s: float, spec: BehaviourSpec,
                     rng: np.random.Generator) -> BehaviourState:
    """The manoeuvre an avoidance of ``cause`` starts with: a back-up (for the causes of
    ``backup_causes``) or the turn, away from the cue (a random side when none is seen) by
    a random angle of ``turn_deg`` (``place_turn_deg`` for ``place``), or for ``place`` with
    ``place_turn = "away_from_memory"`` the turn that faces away from the memory's centre."""
    if math.isfinite(color_bearing):
        sign = -1.0 if color_bearing > 0 else 1.0  # turn away from the cue
    else:
        sign = 1.0 if rng.random() < 0.5 else -1.0
    turn = spec.place_turn_deg if cause == "place" and spec.place_turn_deg is not None else spec.turn_deg
    angle = math.radians(rng.uniform(*turn))
    backup = cause in spec.backup_causes
    if cause == "place" and spec.place_turn == "away_from_memory" and math.isfinite(memory_bearing):
        away = float(wrap_angle(memory_bearing + math.pi))  # the turn that faces away
        sign, angle = (1.0 if away >= 0 else -1.0), abs(away)
        backup = backup and abs(memory_bearing) < math.pi / 2
    turn_s = angle / spec.turn_rate_rad_s
    return (BehaviourState("backup", spec.backup_s, sign, 0.0, turn_s) if backup and spec.backup_s > 0
            else _turn(turn_s, sign, spec, dt_s))


def _manoeuvre(state: BehaviourState, nearest: float, side: float, dt_s: float, spec: BehaviourSpec,
               cruise_m_s: float) -> tuple[BehaviourState, float, float]:
    """One tick of an avoidance manoeuvre (``state.mode`` backup, turn or escape): the
    next state, forward speed and turn rate.  A back-up ends in the turn, the turn in the
    escape, the escape in exploring (at once at a wall with ``escape_at_wall = "explore"``;
    with ``"follow"`` it steers along the wall)."""
    if state.mode == "backup":
        v, w = -spec.backup_speed_m_s, 0.0
        left = state.time_left_s - dt_s
        state = replace(state, time_left_s=left) if left > 1e-9 else _turn(state.turn_s, state.turn_sign, spec, dt_s)
        return state, v, w
    if state.mode == "turn":
        v, w = 0.0, state.turn_sign * spec.turn_rate_rad_s
        left = state.time_left_s - dt_s
        state = (replace(state, time_left_s=left) if left > 1e-9
                 else BehaviourState("escape", spec.escape_s, state.turn_sign, 0.0))
        return state, v, w
    v, w = cruise_m_s, 0.0
    if nearest < spec.wall_distance_m:
        if spec.escape_at_wall == "explore":
            return BehaviourState("explore"), *_explore(0.0, nearest, side, spec, cruise_m_s)
        v, w = _explore(0.0, nearest, side, spec, cruise_m_s)
    left = state.time_left_s - dt_s
    state = replace(state, time_left_s=left) if left > 1e-9 else BehaviourState("explore")
    return state, v, w


def _turn(turn_s: float, sign: float, spec: BehaviourSpec, dt_s: float) -> BehaviourState:
    """The turn of ``turn_s`` seconds towards ``sign``, or, shorter than half a tick, none:
    the escape at once."""
    if turn_s < dt_s / 2:
        return BehaviourState("escape", spec.escape_s, sign, 0.0)
    return BehaviourState("turn", turn_s, sign, 0.0, turn_s)


def _explore(omega: float, nearest: float, side: float, spec: BehaviourSpec,
             cruise_m_s: float) -> tuple[float, float]:
    if nearest >= spec.wall_distance_m:
        return cruise_m_s, omega
    closeness = min(1.0, max(0.0, 1.0 - nearest / spec.wall_distance_m))  # 0 far .. 1 touching
    v = cruise_m_s * max(0.0, 1.0 - 1.5 * closeness)
    return v, side * spec.wall_turn_rad_s * (0.3 + 0.7 * closeness)


def wheels(v: float, omega: float, separation_m: float) -> tuple[float, float]:
    """Differential drive: wheel surface speeds (m/s) for forward speed and turn rate."""
    return v - omega * separation_m / 2, v + omega * separation_m / 2
