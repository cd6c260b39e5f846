"""How good a pose estimate is: position and heading error against the truth."""

from __future__ import annotations


import numpy as np

from ..core.angles import wrap_angle


def pose_errors(x, y, yaw, est_x, est_y, est_yaw) -> tuple[np.ndarray, np.ndarray]:
    """Position error (m) and absolute heading error (rad, wrapped) per sample."""
    pos = np.hypot(np.asarray(x) - est_x, np.asarray(y) - est_y)
    head = np.abs(wrap_angle(np.asarray(yaw) - est_yaw))
    return pos, head


def error_summary(pos: np.ndarray, head: np.ndarray) -> dict:
    """Median, 95th percentile and maximum of the position error (m) and median and 95th
    percentile of the heading error (deg)."""
    if len(pos) == 0:
        return {}
    return {"position_median_m": float(np.median(pos)), "position_p95_m": float(np.percentile(pos, 95)),
            "position_max_m": float(np.max(pos)), "heading_median_deg": float(np.degrees(np.median(head))),
            "heading_p95_deg": float(np.degrees(np.percentile(head, 95)))}
