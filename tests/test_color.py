"""OpenCV colour detection on synthetic frames."""

import math

import numpy as np
import pytest

from snn_rat.perception.color import color_mask, detect_colors


def frame(h=48, w=64, rgb=(128, 128, 128)):
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = rgb
    return img


def test_red_fraction_and_centroid_bearing():
    img = frame()
    img[:, 48:64] = (220, 20, 20)  # right quarter is red
    blob = detect_colors(img, ["red"], hfov_deg=60)["red"]
    assert blob.fraction == pytest.approx(0.25)
    assert blob.centroid_px == pytest.approx(56.0)
    focal = 32 / math.tan(math.radians(30))
    assert blob.bearing_rad == pytest.approx(math.atan((32 - 56) / focal))
    assert blob.bearing_rad < 0  # right of centre is a negative (clockwise) bearing


def test_red_wraps_around_hue_zero():
    img = frame()
    img[:, :10] = (230, 10, 40)   # hue just below 180 (magenta side)
    img[:, 10:20] = (230, 40, 10)  # hue just above 0 (orange side)
    assert color_mask(img, "red").sum() == 20 * 48


def test_no_colour_gives_zero_and_nan_bearing():
    blob = detect_colors(frame(), ["red", "green", "blue"])
    for b in blob.values():
        assert b.fraction == 0.0 and math.isnan(b.bearing_rad)


def test_grey_white_and_dark_red_are_not_red():
    img = frame()
    img[:16] = (255, 255, 255)
    img[16:32] = (30, 5, 5)  # too dark to be called red
    assert detect_colors(img, ["red"])["red"].fraction == 0.0


def test_green_and_blue_are_told_apart():
    img = frame()
    img[:, :32] = (20, 180, 30)
    img[:, 32:] = (20, 40, 200)
    res = detect_colors(img, ["green", "blue", "red"])
    assert res["green"].fraction == pytest.approx(0.5)
    assert res["blue"].fraction == pytest.approx(0.5)
    assert res["red"].fraction == 0.0
    assert res["green"].bearing_rad > 0 > res["blue"].bearing_rad


def test_bad_input_is_rejected_clearly():
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        detect_colors(np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        detect_colors(np.zeros((4, 4, 3), dtype=float))
    with pytest.raises(KeyError, match="unknown colour 'mauve'"):
        color_mask(frame(), "mauve")
