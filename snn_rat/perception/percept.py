"""One tick's perception: the colours in the camera frame and the LiDAR wall reflex.

Colour detection runs on the frame itself (:mod:`snn_rat.perception.color`), so it works
on a rendered frame as on a real camera's; a frame is analysed once, when it is new, and
its result kept until the next frame arrives.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..worlds.observation import Observation
from .color import ColorBlob, detect_colors
from .lidar import wall_steer


@dataclass(frozen=True)
class Percept:
    """``colors``: name -> :class:`ColorBlob` (fraction, bearing); ``wall``: nearest return
    ahead (m) and the freer side (+1 left, -1 right)."""

    colors: dict[str, ColorBlob]
    wall: tuple[float, float]


class Perception:
    """Turns observations into percepts; remembers the last frame's colours."""

    def __init__(self, colors: tuple[str, ...], wall_sector_deg: float):
        self.colors = tuple(colors)
        self.wall_sector_deg = wall_sector_deg
        self._frame_t: float | None = None
        self._colors: dict[str, ColorBlob] = {}

    def reset(self) -> None:
        self._frame_t = None
        self._colors = {}

    def colors_of(self, obs: Observation) -> dict[str, ColorBlob]:
        cam = obs.camera
        if cam.t != self._frame_t:
            self._colors = detect_colors(cam.image, self.colors, cam.hfov_deg)
            self._frame_t = cam.t
        return self._colors

    def __call__(self, obs: Observation) -> Percept:
        return Percept(colors=self.colors_of(obs),
                       wall=wall_steer(obs.lidar.angles, obs.lidar.ranges, self.wall_sector_deg))
