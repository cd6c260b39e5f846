"""Which way the robot turns at a colour avoidance, measured from the true pose.

For each avoidance of cause ``color`` in a phase (its onset at ``t0``), with ``b(t)`` the
bearing (rad, counter-clockwise from the true heading) of the red arc's centre seen from
the true position:

- *left behind*: ``|b(t0 + after_s)| > 90 deg`` (three seconds after the onset by default:
  the arc is behind the robot);
- *off-axis*: ``|b(t0)| >= side_deg`` (10 deg): the arc lay to one side at the onset;
  such an avoidance *turns away* when the first tick of its turn rotates the robot to the
  other side (``sign(omega) = -sign(b(t0))``, ``omega`` the commanded turn rate,
  ``right - left`` wheel speed).

``python -m snn_rat.tasks.closed_loop.turns RUN [RUN ...] [--phase test]`` prints them per
run.
"""

from __future__ import annotations

import math

import numpy as np

from ..spatial.place import observe_landmarks

def arc_bearing(x, y, yaw, arena, color: str = "red") -> np.ndarray:
    """Bearing (rad, in ``(-pi, pi]``) of the centre of the first ``color`` arc from each pose."""
    arc = next(a for a in arena.arcs if a.color == color)
    c = math.radians(arc.center_deg)
    centre = [(arena.radius_m * math.cos(c), arena.radius_m * math.sin(c))]
    pos = np.stack(np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float)), axis=-1)
    return observe_landmarks(pos, yaw, centre)[1][..., 0]


def turn_measures(ticks: dict, events: list[dict], arena, turn_mode: int, after_s: float = 3.0,
                  side_deg: float = 10.0) -> dict:
    """The measures of the module's docstring over the ``color`` avoidances in ``events``
    (one phase), from the phase's tick record (``t``, ``x``, ``y``, ``yaw``, ``mode``,
    ``left``, ``right``); ``turn_mode``: the ``mode`` code of a turn on the spot."""
    t = np.asarray(ticks["t"])
    b = arc_bearing(ticks["x"], ticks["y"], ticks["yaw"], arena)
    mode = np.asarray(ticks["mode"])
    omega = np.asarray(ticks["right"]) - np.asarray(ticks["left"])
    n = behind = off_axis = away = 0
    for ev in events:
        if ev.get("cause") != "color":
            continue
        k = int(np.searchsorted(t, ev["t"] - 1e-9))
        later = int(np.searchsorted(t, ev["t"] + after_s - 1e-9))
        if later >= len(t):
            continue  # the phase ended first: not scored
        n += 1
        behind += bool(abs(b[later]) > math.pi / 2)
        if abs(b[k]) >= math.radians(side_deg):
            off_axis += 1
            turning = np.flatnonzero(mode[k:] == turn_mode)
            if turning.size:
                away += bool(np.sign(omega[k + turning[0]]) == -np.sign(b[k]))
    return {"color_avoidances": n, "left_red_behind": behind, "off_axis": off_axis, "turned_away": away}
