"""Colour detection with OpenCV: HSV thresholds from a named-colour table.

A pixel belongs to a colour when its hue lies in one of the colour's hue ranges and its
saturation and value are above the colour's minima (OpenCV scales: hue 0-179, S and V
0-255).  Red wraps around hue 0, so it has two ranges.

For each colour the detector returns the fraction of matching pixels and the bearing of
their horizontal centroid, from a pinhole model of the camera::

    f = (W / 2) / tan(hfov / 2)          focal length in pixels
    bearing = atan((W / 2 - u_c) / f)    rad, positive to the left (counter-clockwise)

where ``u_c`` is the centroid column measured from the image's left edge (pixel centres at
``u + 0.5``).  It works on any ``HxWx3 uint8`` RGB image, rendered or synthetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import cv2
import numpy as np


@dataclass(frozen=True)
class HsvRange:
    """One colour: hue intervals (inclusive, OpenCV units) and saturation/value minima."""

    hues: tuple[tuple[int, int], ...]
    s_min: int = 100
    v_min: int = 50


COLOR_TABLE: dict[str, HsvRange] = {
    "red": HsvRange(hues=((0, 8), (172, 179))),
    "orange": HsvRange(hues=((9, 19),)),
    "yellow": HsvRange(hues=((20, 34),)),
    "green": HsvRange(hues=((35, 85),)),
    "blue": HsvRange(hues=((95, 130),)),
}


@dataclass(frozen=True)
class ColorBlob:
    """Detection result: pixel ``fraction`` in [0, 1] and centroid ``bearing_rad`` (NaN if
    none); ``left_rad`` / ``right_rad``: bearings of the left and right boundary of the
    widest run of columns holding the colour, NaN where that run reaches the image border
    (the boundary is then not seen).  Bearings are counter-clockwise positive, 0 ahead.
    ``fraction_left`` / ``fraction_right``: the pixel fraction of the left and right half
    of the frame (the visual hemifields: columns left and right of the centre)."""

    fraction: float
    bearing_rad: float
    centroid_px: float
    left_rad: float = math.nan
    right_rad: float = math.nan
    fraction_left: float = 0.0
    fraction_right: float = 0.0


def color_mask(image: np.ndarray, color: str, table: dict[str, HsvRange] = COLOR_TABLE) -> np.ndarray:
    """Boolean ``HxW`` mask of the pixels of ``color`` in an RGB ``uint8`` image."""
    _check_image(image)
    try:
        rng = table[color]
    except KeyError:
        raise KeyError(f"unknown colour {color!r}; known: {', '.join(sorted(table))}") from None
    hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV)
    mask = np.zeros(image.shape[:2], dtype=np.uint8)
    for lo, hi in rng.hues:
        mask |= cv2.inRange(hsv, (lo, rng.s_min, rng.v_min), (hi, 255, 255))
    return mask.astype(bool)


def detect_colors(image: np.ndarray, colors: Iterable[str] = ("red",), hfov_deg: float = 60.0,
                  table: dict[str, HsvRange] = COLOR_TABLE) -> dict[str, ColorBlob]:
    """Pixel fraction and centroid bearing of each named colour in ``image``."""
    _check_image(image)
    h, w = image.shape[:2]
    focal = (w / 2) / math.tan(math.radians(hfov_deg) / 2)
    cols = np.arange(w) + 0.5
    out = {}
    for name in colors:
        mask = color_mask(image, name, table)
        count = int(mask.sum())
        if count == 0:
            out[name] = ColorBlob(0.0, math.nan, math.nan)
            continue
        per_col = mask.sum(axis=0)
        u = float((per_col * cols).sum() / count)
        left, right = _edges(per_col > 0, w, focal)
        half = w // 2
        out[name] = ColorBlob(count / (h * w), math.atan((w / 2 - u) / focal), u, left, right,
                              float(per_col[:half].sum()) / (h * half), float(per_col[half:].sum()) / (h * (w - half)))
    return out


def _edges(present: np.ndarray, w: int, focal: float) -> tuple[float, float]:
    """Bearings of the two boundaries of the widest run of ``present`` columns: the left
    boundary of column ``u0`` lies at image coordinate ``u0``, the right one of ``u1`` at
    ``u1 + 1``; a boundary on the image border is NaN."""
    idx = np.flatnonzero(present)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate(([idx[0]], idx[breaks + 1]))
    ends = np.concatenate((idx[breaks], [idx[-1]]))
    j = int(np.argmax(ends - starts))
    u0, u1 = int(starts[j]), int(ends[j])
    left = math.atan((w / 2 - u0) / focal) if u0 > 0 else math.nan
    right = math.atan((w / 2 - (u1 + 1)) / focal) if u1 < w - 1 else math.nan
    return left, right


def _check_image(image: np.ndarray) -> None:
    if not (isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3
            and image.dtype == np.uint8):
        shape = getattr(image, "shape", None)
        dtype = getattr(image, "dtype", type(image).__name__)
        raise ValueError(f"expected an HxWx3 uint8 RGB image, got shape {shape} dtype {dtype}")


def encode_jpeg(image: np.ndarray, quality: int = 90) -> bytes:
    """An RGB ``HxWx3 uint8`` image as JPEG bytes (baseline, 4:2:0, ``quality`` 1-100);
    the same image gives the same bytes with the same libjpeg."""
    _check_image(image)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                           [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the frame as JPEG")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """JPEG bytes back to an RGB ``HxWx3 uint8`` image."""
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("not a JPEG image OpenCV can decode")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
