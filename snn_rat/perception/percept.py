"""One tick's perception: the colours in the camera frame and the LiDAR wall reflex.

Colour detection runs on the frame itself (:mod:`snn_rat.perception.color`), so it works
on a rendered frame as on a real camera's.  Each sensor reading is analysed once, when it
is new (its ``t`` changes), and the result kept until the next one arrives: the camera and
the LiDAR run at 10 Hz, the tick at 20 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..worlds.observation import CameraFrame, LidarScan, Observation
from .color import ColorBlob, detect_colors
from .lidar import wall_steer


@dataclass(frozen=True)
class Percept:
    """``colors``: name -> :class:`ColorBlob` (fraction, bearing); ``wall``: nearest return
    ahead (m) and the freer side (+1 left, -1 right)."""

    colors: dict[str, ColorBlob]
    wall: tuple[float, float]


class FrameColors:
    """The named colours of the latest camera frame, found once per frame."""

    def __init__(self, colors: tuple[str, ...]):
        self.colors = tuple(colors)
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._found: dict[str, ColorBlob] = {}

    def __call__(self, frame: CameraFrame) -> dict[str, ColorBlob]:
        if frame.t != self._t:
            self._found = detect_colors(frame.image, self.colors, frame.hfov_deg)
            self._t = frame.t
        return self._found


class Perception:
    """Turns observations into percepts; remembers the last frame's colours and the last
    scan's wall reflex."""

    def __init__(self, colors: tuple[str, ...], wall_sector_deg: float):
        self.frame_colors = FrameColors(colors)
        self.colors = self.frame_colors.colors
        self.wall_sector_deg = wall_sector_deg
        self.reset()

    def reset(self) -> None:
        self.frame_colors.reset()
        self._scan_t: float | None = None
        self._wall: tuple[float, float] = (0.0, 0.0)

    def wall_of(self, scan: LidarScan) -> tuple[float, float]:
        if scan.t != self._scan_t:
            self._wall = wall_steer(scan.angles, scan.ranges, self.wall_sector_deg)
            self._scan_t = scan.t
        return self._wall

    def __call__(self, obs: Observation) -> Percept:
        return Percept(colors=self.frame_colors(obs.camera), wall=self.wall_of(obs.lidar))
