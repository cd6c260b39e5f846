"""The arena as data: a round open field, its coloured wall arcs, its road-bumper fields,
its zones and the robot's start (:class:`ArenaSpec`), engine-free (no engine is imported
here); :func:`snn_rat.worlds.spec.load_arena` reads one from ``sim/arenas``.  Lengths are in
metres, angles in degrees (``*_deg``).

Arena frame: origin at the centre of the floor, z up; a bearing of 0 deg points along +x
and bearings grow counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..core.config import Check

# Colours the arena may use, as RGBA for the renderer.  Colour *detection* thresholds live
# in :mod:`snn_rat.perception.color` (HSV); the two tables share these names.
COLORS_RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.08, 0.08, 1.0),
    "green": (0.10, 0.65, 0.15, 1.0),
    "blue": (0.10, 0.20, 0.85, 1.0),
    "yellow": (0.90, 0.85, 0.10, 1.0),
    "white": (0.88, 0.88, 0.86, 1.0),
    "grey": (0.55, 0.55, 0.55, 1.0),
    "dark_grey": (0.30, 0.30, 0.32, 1.0),
    "black": (0.08, 0.08, 0.08, 1.0),
    "orange": (0.95, 0.55, 0.10, 1.0),
}


def _check_color(check: Check, name: str, value: str) -> None:
    check.that(value in COLORS_RGBA, name,
               f"must be one of {', '.join(sorted(COLORS_RGBA))} (got {value!r})")


BANDS = ("full", "lower", "upper")  # the heights of the wall an arc may cover


@dataclass(frozen=True)
class WallArc:
    """A coloured stretch of the wall: the visual cue (red by default), ``width_deg`` wide
    about the bearing ``center_deg``.  ``band``: the height it covers, ``"full"`` (the
    wall's whole height), ``"lower"`` or ``"upper"`` (the lower or upper half of
    ``wall_height_m``).  Two arcs may share bearings only in different halves: a compound
    cue (a red lower band under a blue upper one) whose elements look the same alone or
    together.  A band is paint only: the wall is one wall to the LiDAR and to the body."""

    color: str = "red"
    center_deg: float = 0.0
    width_deg: float = 60.0
    band: str = "full"
    HASH_NEUTRAL = {"band": "full"}  # added after runs were hashed: left out of the hash at its default

    def validate(self, check: Check) -> None:
        _check_color(check, "color", self.color)
        check.that(0 < self.width_deg <= 360, "width_deg",
                   f"must be in (0, 360] (got {self.width_deg!r})")
        check.that(self.band in BANDS, "band", f"must be one of {', '.join(BANDS)} (got {self.band!r})")

    def overlaps(self, other: "WallArc") -> bool:
        """Whether the two arcs share bearings (arcs that only touch at an end do not)."""
        d = abs((self.center_deg - other.center_deg + 180.0) % 360.0 - 180.0)
        return d < (self.width_deg + other.width_deg) / 2


@dataclass(frozen=True)
class BumperField:
    """A field of ``count`` parallel road-bumper bars.

    The field's centre lies at ``distance_m`` from the arena centre on bearing
    ``center_deg``.  Bars run across that radial line (rotated by ``orientation_deg``) and
    follow each other ``spacing_m`` apart (centre to centre) along it.  Each bar is a
    trapezoidal prism: ``height_m`` high, ``width_m`` wide at the floor, ``top_width_m`` at
    the top, ``length_m`` long.
    """

    center_deg: float = 0.0
    distance_m: float = 0.7
    count: int = 3
    spacing_m: float = 0.2
    height_m: float = 0.025
    width_m: float = 0.14
    top_width_m: float = 0.02
    length_m: float = 0.9
    orientation_deg: float = 0.0

    def validate(self, check: Check) -> None:
        check.positive(self, "height_m", "width_m", "length_m", "count")
        check.non_negative(self, "distance_m", "top_width_m")
        check.that(self.height_m <= 0.05, "height_m",
                   f"must be <= 0.05 m: a road bumper is a low bar (got {self.height_m!r})")
        check.that(self.top_width_m < self.width_m, "top_width_m",
                   f"must be smaller than width_m={self.width_m} (got {self.top_width_m!r})")
        if self.count > 1:
            check.that(self.spacing_m >= self.width_m, "spacing_m",
                       f"must be >= width_m={self.width_m} so bars do not overlap (got {self.spacing_m!r})")

    def bars(self) -> list[tuple[float, float, float]]:
        """Centre ``(x, y)`` and yaw (rad) of every bar; the bar's length runs along its local y."""
        b = math.radians(self.center_deg)
        yaw = b + math.radians(self.orientation_deg)
        ux, uy = math.cos(yaw), math.sin(yaw)  # along the direction of travel over the bars
        cx, cy = self.distance_m * math.cos(b), self.distance_m * math.sin(b)
        out = []
        for i in range(self.count):
            off = (i - (self.count - 1) / 2) * self.spacing_m
            out.append((cx + off * ux, cy + off * uy, yaw))
        return out

    def corners(self) -> list[tuple[float, float]]:
        """Floor-level corners of every bar (for the inside-the-arena check and plots)."""
        pts = []
        for x, y, yaw in self.bars():
            c, s = math.cos(yaw), math.sin(yaw)
            for dx in (-self.width_m / 2, self.width_m / 2):
                for dy in (-self.length_m / 2, self.length_m / 2):
                    pts.append((x + c * dx - s * dy, y + s * dx + c * dy))
        return pts


@dataclass(frozen=True)
class RedZone:
    """The area where the bumpers of field ``bumper_field`` lie, grown by ``margin_m``.

    Entries into it are what an experiment counts, also in phases that remove the bars.
    With ``arc`` (an index into the arena's ``arcs``) the zone keeps that shape but stands in
    front of that arc instead: rotated about the centre by the arc's bearing less the
    bumper field's (``blue_zone``: the place in front of a second cue that has no bars).
    """

    bumper_field: int = 0
    margin_m: float = 0.12  # about the robot's half-length: touching a bar counts as entering
    arc: int = -1           # -1: where the bumper field lies

    def validate(self, check: Check) -> None:
        check.non_negative(self, "margin_m", "bumper_field")
        check.that(self.arc >= -1, "arc", f"must be -1 (the bumpers' place) or an index into arcs (got {self.arc})")


ZONES = ("red_zone", "blue_zone")  # the arena's zones; entries into each are counted


def zone_frame(bf: BumperField, margin_m: float) -> tuple[float, float, float, float, float]:
    """Centre ``(x, y)``, yaw and half-extents (along the travel, across it) of a zone."""
    bars = bf.bars()
    cx = sum(b[0] for b in bars) / len(bars)
    cy = sum(b[1] for b in bars) / len(bars)
    half_along = (bf.count - 1) * bf.spacing_m / 2 + bf.width_m / 2 + margin_m
    half_across = bf.length_m / 2 + margin_m
    return cx, cy, bars[0][2], half_along, half_across


@dataclass(frozen=True)
class Start:
    """The robot's start pose (the paper starts it at the centre)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class ArenaSpec:
    """A round open field with a coloured cue arc and road bumpers."""

    name: str = "open_field"
    radius_m: float = 1.3
    wall_height_m: float = 0.4
    wall_thickness_m: float = 0.05
    segments: int = 72
    wall_color: str = "white"
    floor_color: str = "dark_grey"
    floor_friction: float = 1.0
    arcs: tuple[WallArc, ...] = (WallArc(),)
    bumpers_enabled: bool = True
    bumpers: tuple[BumperField, ...] = (BumperField(),)
    start: Start = field(default_factory=Start)
    red_zone: RedZone | None = field(default_factory=RedZone)
    blue_zone: RedZone | None = None   # a second zone, e.g. in front of a second cue (``arc = 1``)

    def validate(self, check: Check) -> None:
        check.positive(self, "radius_m", "wall_thickness_m", "floor_friction")
        for name in ZONES:
            z = getattr(self, name)
            if z is None:
                continue
            check.that(z.bumper_field < len(self.bumpers), f"{name}.bumper_field",
                       f"names bumper field {z.bumper_field}, but the arena has {len(self.bumpers)}")
            check.that(z.arc < len(self.arcs), f"{name}.arc",
                       f"names arc {z.arc}, but the arena has {len(self.arcs)}")
        check.that(self.wall_height_m >= 0.3, "wall_height_m",
                   f"must be >= 0.3 m so the LiDAR sees the wall (got {self.wall_height_m!r})")
        check.that(self.segments >= 48, "segments",
                   f"must be >= 48 so the wall reads as a circle (got {self.segments!r})")
        _check_color(check, "wall_color", self.wall_color)
        _check_color(check, "floor_color", self.floor_color)
        for j, b in enumerate(self.arcs):
            for i, a in enumerate(self.arcs[:j]):
                check.that(not a.overlaps(b) or (a.band != b.band and "full" not in (a.band, b.band)),
                           f"arcs[{j}].band", f"= {b.band!r}: arcs[{j}] shares bearings with arcs[{i}] "
                           f"(band {a.band!r}); arcs that overlap must cover different halves of the wall, "
                           f"band = \"lower\" and band = \"upper\"")
        for i, bf in enumerate(self.bumpers):
            for x, y in bf.corners():
                r = math.hypot(x, y)
                check.that(r < self.radius_m, f"bumpers[{i}]",
                           f"lies outside the arena: a bar corner at ({x:.2f}, {y:.2f}) m is "
                           f"{r:.2f} m from the centre, radius_m is {self.radius_m}")
        r0 = math.hypot(self.start.x_m, self.start.y_m)
        check.that(r0 < self.radius_m - 0.15, "start",
                   f"must leave room for the robot inside the wall (start is {r0:.2f} m from the "
                   f"centre, radius_m is {self.radius_m})")

    def zones(self) -> tuple[str, ...]:
        """Names of the zones this arena defines, of :data:`ZONES`."""
        return tuple(n for n in ZONES if getattr(self, n) is not None)

    def _zone_frame(self, zone: str):
        z = getattr(self, zone) if zone in ZONES else None
        if z is None:
            return None
        bf = self.bumpers[z.bumper_field]
        cx, cy, yaw, a, b = zone_frame(bf, z.margin_m)
        if z.arc >= 0:
            rot = math.radians(self.arcs[z.arc].center_deg - bf.center_deg)
            c, s = math.cos(rot), math.sin(rot)
            cx, cy, yaw = c * cx - s * cy, s * cx + c * cy, yaw + rot
        return cx, cy, yaw, a, b

    def zone_polygon(self, zone: str = "red_zone") -> list[tuple[float, float]]:
        """Corners of a zone (empty if the arena defines none of that name)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return []
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        return [(cx + c * u - s * v, cy + s * u + c * v) for u, v in ((-a, -b), (a, -b), (a, b), (-a, b))]

    def distance_to_zone(self, x: float, y: float, zone: str = "red_zone") -> float:
        """Distance (m) from ``(x, y)`` to the zone's rectangle, 0 inside (inf: no such zone)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return math.inf
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - cx, y - cy
        return math.hypot(max(abs(c * dx + s * dy) - a, 0.0), max(abs(-s * dx + c * dy) - b, 0.0))

    def in_zone(self, x: float, y: float, zone: str = "red_zone") -> bool:
        """Whether the point ``(x, y)`` lies in the zone (the red zone by default)."""
        fr = self._zone_frame(zone)
        if fr is None:
            return False
        cx, cy, yaw, a, b = fr
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - cx, y - cy
        return abs(c * dx + s * dy) <= a and abs(-s * dx + c * dy) <= b

    def banded(self) -> bool:
        """Whether some arc covers only half the wall's height (the worlds then paint each
        wall segment's lower and upper half apart)."""
        return any(a.band != "full" for a in self.arcs)

    def segment_bands(self) -> list[tuple[str, str]]:
        """Colour names of each wall segment's lower and upper half (the two equal where no
        band covers it); segment k spans bearings [k, k+1] * 360/segments."""
        out = []
        for k in range(self.segments):
            mid = (k + 0.5) * 360.0 / self.segments
            lower = upper = self.wall_color
            for arc in self.arcs:  # later arcs paint over earlier ones
                d = (mid - arc.center_deg + 180.0) % 360.0 - 180.0
                if abs(d) <= arc.width_deg / 2:
                    lower = arc.color if arc.band != "upper" else lower
                    upper = arc.color if arc.band != "lower" else upper
            out.append((lower, upper))
        return out

    def showing(self, cues=None, offset_deg: float = 0.0, floor_color: str | None = None) -> "ArenaSpec":
        """The arena as a phase shows it: every arc turned counter-clockwise by
        ``offset_deg``; with ``cues`` (colour names) the arcs of other colours painted in the
        wall's colour; with ``floor_color`` the floor repainted.  The shape (walls, bars,
        zones) is the same.  Raises ValueError for a colour the worlds do not know."""
        arena = self
        if offset_deg:
            arena = replace(arena, arcs=tuple(replace(a, center_deg=a.center_deg + offset_deg) for a in arena.arcs))
        if cues is not None:
            if isinstance(cues, str) or not all(isinstance(c, str) for c in cues):
                raise ValueError(f"reset option cues must be a list of colour names (got {cues!r})")
            arena = replace(arena, arcs=tuple(a if a.color in cues else replace(a, color=self.wall_color)
                                              for a in arena.arcs))
        if floor_color is not None:
            if floor_color not in COLORS_RGBA:
                raise ValueError(f"reset option floor_color must be one of {', '.join(sorted(COLORS_RGBA))} "
                                 f"(got {floor_color!r})")
            arena = replace(arena, floor_color=floor_color)
        return arena

    def segment_colors(self) -> list[str]:
        """Colour name of each wall segment; segment k spans bearings [k, k+1] * 360/segments
        (an arc's band paints the segment too: :meth:`segment_bands` tells the halves apart)."""
        out = []
        for k in range(self.segments):
            mid = (k + 0.5) * 360.0 / self.segments
            color = self.wall_color
            for arc in self.arcs:  # later arcs paint over earlier ones
                d = (mid - arc.center_deg + 180.0) % 360.0 - 180.0
                if abs(d) <= arc.width_deg / 2:
                    color = arc.color
            out.append(color)
        return out
