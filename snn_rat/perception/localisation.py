"""Where the robot is: path integration corrected by landmarks (an extended Kalman filter).

The pose the grid cells read is an estimate ``s = (x, y, psi)`` (m, m, rad; arena frame),
not raw odometry: wheel odometry drifts, and crossing the road bumpers throws it off by
tens of centimetres.  The robot knows its arena (a rat that has explored it does): a
circular wall of radius ``R`` around the centre ``c``, and coloured arcs on it, each from
``a0`` to ``a1`` (counter-clockwise, deg).

**Prediction** (every tick) from the odometry increment.  With ``o_k`` the odometry pose
(wheels for distance, gyro for heading, as the robot reports it), the motion in the body
frame is ``delta = R(-o_{k-1,psi}) (o_k - o_{k-1})_xy`` and ``dpsi = wrap(o_{k,psi} -
o_{k-1,psi})``; then ``p <- p + R(psi) delta``, ``psi <- psi + dpsi`` and
``P <- F P F^T + Q`` with ``F = d s' / d s``.  ``Q`` grows with the distance and the turn
(``sigma = a + b |delta|`` along and across, ``sigma_psi = c + d |dpsi|``), and by
``rough_factor`` while the IMU reports vibration above ``rough_m_s2`` (on the bumpers the
wheels slip).

**Landmarks** (each when its sensor reading is new):

- *The wall* (LiDAR): the centre of a circle of the known radius fitted to the scan's
  returns (Gauss-Newton on ``|q_i - z| - R`` with outliers beyond ``wall_inlier_m``
  dropped: rays that hit the floor or a bumper while the robot tilts).  It measures the
  centre in the robot frame, ``h_c(s) = R(-psi)(c - p)``: the distance to the centre and
  its bearing; the position around the centre and the heading together stay free (a
  circle looks the same from every side).
- *The arcs' ends* (camera): the left boundary of a colour's run of columns in the frame is
  the arc's counter-clockwise end ``e1 = c + R(cos a1, sin a1)``, the right boundary the
  other end ``e0``, when the boundary lies inside the frame.  From the camera at
  ``k = p + R(psi) o_cam`` the bearing is ``h_e(s) = wrap(atan2(e - k) - psi)``.  This fixes
  the heading, and with the wall, the pose.

Each landmark is weighed by the paper's landmark response (eq. 8,
:func:`snn_rat.spatial.place.landmark_response`, here :func:`landmark_weight`): ``LP = exp(-(d - d^ref)^2 / sigma_d^2 -
wrap(theta - theta^ref)^2 / sigma_theta^2)`` of what is seen ``(d, theta)`` against what the
estimate expects ``(d^ref, theta^ref)``; the measurement noise is ``R / max(LP, lp_min)``,
so a landmark that agrees counts fully and one far from expectation (a misfit, a reflection)
barely counts.  The update is the standard EKF one: ``K = P H^T (H P H^T + R)^-1``,
``s <- s + K nu``, ``P <- (I - K H) P``.

**Lost and found.**  With no start pose (``reset(None)``, a random start), or when the wall
has disagreed with the estimate ``lost_after`` times in a row (``LP < lp_lost``), the
filter is *lost*: it waits for a wall fix and at least one arc end in the same tick and
solves for the pose directly.  With the centre seen at distance ``d`` and bearing ``beta``
the robot lies on the circle ``p = c + d (cos phi, sin phi)`` with heading ``psi = phi + pi
- beta``; the arc ends' bearings then fix ``phi`` (scanned in ``0.5 deg`` steps, refined to
the minimum).  A solution is taken when it explains every arc end seen within
``init_tol_deg`` and no other ``phi`` does.  While lost the robot turns on the spot
(``behaviour`` mode ``orient``), as a rat placed in an arena looks around.

Why an EKF: the pose is unimodal once found (the wall fixes distance to the centre to
millimetres, the arcs the heading to a degree), every measurement is a smooth function of
the pose, and the filter costs tens of microseconds per tick; the one multimodal moment,
finding the pose from nothing, is solved in closed form above instead of carrying a
particle cloud all the time.

``mode = "odometry"`` passes the odometry pose through (the control condition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.angles import wrap_angle
from ..core.linalg import dot, matmul
from ..worlds.observation import Pose
from .wall import RayDirections, WallFix, fit_wall

MODES = ("landmarks", "odometry")


@dataclass(frozen=True)
class LocaliserSpec:
    """The experiment's ``[localiser]`` table (noise in m and rad unless named in deg)."""

    odom_sigma_m: float = 0.002           # Q: along and across, per tick ...
    odom_sigma_per_m: float = 0.05        # ... plus this per metre driven
    odom_sigma_yaw_rad: float = 0.0005    # Q: heading per tick ...
    odom_sigma_yaw_per_rad: float = 0.02  # ... plus this per radian turned
    rough_m_s2: float = 5.0               # IMU vibration above this: on rough ground
    rough_factor: float = 8.0             # Q times this on rough ground (wheel slip)
    wall_inlier_m: float = 0.04           # wall-fit residual beyond this: not the wall
    wall_min_points: int = 60             # fewer inliers: no wall fix
    wall_sigma_m: float = 0.01            # floor of the wall fix's noise
    edge_sigma_deg: float = 1.5           # an arc end's bearing noise (one pixel is ~0.94 deg)
    sigma_d_m: float = 0.15               # eq. 8: distance tolerance of the landmark response
    sigma_theta_deg: float = 12.0         # eq. 8: bearing tolerance
    lp_min: float = 0.02                  # R / max(LP, lp_min)
    lp_lost: float = 0.01                 # the wall this far from expectation ...
    lost_after: int = 20                  # ... this many fixes in a row: lost
    init_tol_deg: float = 4.0             # a pose found from nothing explains every arc end this well
    init_sigma_m: float = 0.03            # and starts with this uncertainty
    init_sigma_yaw_deg: float = 2.0

    def validate(self, check) -> None:
        check.positive(self, "odom_sigma_m", "odom_sigma_yaw_rad", "wall_inlier_m", "wall_min_points",
                       "wall_sigma_m", "edge_sigma_deg", "sigma_d_m", "sigma_theta_deg", "lp_min",
                       "lost_after", "init_tol_deg", "init_sigma_m", "init_sigma_yaw_deg")
        check.non_negative(self, "odom_sigma_per_m", "odom_sigma_yaw_per_rad", "rough_m_s2", "lp_lost")
        check.that(self.rough_factor >= 1, "rough_factor", f"must be >= 1 (got {self.rough_factor!r})")


@dataclass(frozen=True)
class ArenaMap:
    """What the robot knows of its arena: the wall circle and the arcs' ends (arena frame)."""

    radius_m: float
    centre: tuple[float, float] = (0.0, 0.0)
    arcs: tuple[tuple[str, float, float], ...] = ()  # (colour, a0, a1) in rad, a0 < a1 counter-clockwise

    @classmethod
    def from_arena(cls, arena) -> "ArenaMap":
        arcs = tuple((a.color, math.radians(a.center_deg - a.width_deg / 2), math.radians(a.center_deg + a.width_deg / 2))
                     for a in arena.arcs)
        return cls(radius_m=arena.radius_m, arcs=arcs)

    def ends(self, color: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(e0, e1)`` of every arc of ``color``: its clockwise and counter-clockwise ends."""
        c, r = np.asarray(self.centre, float), self.radius_m
        return [(c + r * np.array([math.cos(a0), math.sin(a0)]), c + r * np.array([math.cos(a1), math.sin(a1)]))
                for col, a0, a1 in self.arcs if col == color]


def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def landmark_weight(dd: float, dth: float, sigma_d: float, sigma_theta: float) -> float:
    """Eq. 8 for one landmark, in scalars (the estimator calls it several times a tick):
    ``exp(-dd^2 / sigma_d^2 - wrap(dth)^2 / sigma_theta^2)``; the same number as
    :func:`snn_rat.spatial.place.landmark_response` with one landmark (tested)."""
    dth = wrap_angle(dth)
    return math.exp(-dd * dd / (sigma_d * sigma_d) - dth * dth / (sigma_theta * sigma_theta))


class Localiser:
    """The pose estimate of one phase (see the module text); :meth:`update` once per tick."""

    def __init__(self, spec: LocaliserSpec, arena: ArenaMap, camera_offset_m: tuple[float, float],
                 mode: str = "landmarks"):
        if mode not in MODES:
            raise ValueError(f"localisation must be one of {MODES} (got {mode!r})")
        self.spec, self.map, self.mode = spec, arena, mode
        self.o_cam = np.asarray(camera_offset_m, float)
        self.sigma_theta = math.radians(spec.sigma_theta_deg)
        self._directions = RayDirections()
        self.edge_var = math.radians(spec.edge_sigma_deg) ** 2
        self.reset(None)

    # ------------------------------------------------------------------ state

    def reset(self, start: Pose | None) -> None:
        """A new phase: ``start`` known (the arena's start pose) or ``None`` (lost)."""
        self.s = np.zeros(3) if start is None else np.array([start.x, start.y, start.yaw], float)
        self.P = np.diag([1e-6, 1e-6, 1e-6])
        self.localised = start is not None or self.mode == "odometry"
        self._odom: np.ndarray | None = None
        self._scan_t = self._frame_t = None
        self._disagree = 0
        self.n_wall = self.n_edge = self.n_found = 0

    @property
    def pose(self) -> Pose:
        return Pose(float(self.s[0]), float(self.s[1]), float(wrap_angle(self.s[2])))

    def update(self, obs, colors: dict) -> Pose:
        """Fold in the tick's odometry, and the scan and frame when they are new."""
        o = obs.odom_pose
        if self.mode == "odometry":
            self.s = np.array([o.x, o.y, o.yaw])
            return o
        odom = np.array([o.x, o.y, o.yaw])
        if self._odom is not None:
            rough = obs.imu.peak > self.spec.rough_m_s2
            self._predict(odom, rough)
        self._odom = odom
        fix = None
        if obs.lidar.t != self._scan_t:
            self._scan_t = obs.lidar.t
            guess = self._expected_centre() if self.localised else None
            sp = self.spec
            fix = fit_wall(obs.lidar.angles, obs.lidar.ranges, self.map.radius_m, sp.wall_inlier_m,
                           sp.wall_min_points, guess, sp.wall_sigma_m, self._directions)
        edges = []
        if obs.camera.t != self._frame_t:
            self._frame_t = obs.camera.t
            edges = self._edges(colors)
        if not self.localised:
            if fix is not None and edges:
                self._find(fix, edges)
            return self.pose
        if fix is not None:
            self._update_wall(fix)
        for bearing, end in edges:
            self._update_edge(bearing, end)
        return self.pose

    # ------------------------------------------------------------------ filter

    def _predict(self, odom: np.ndarray, rough: bool) -> None:
        sp = self.spec
        c0, s0 = math.cos(self._odom[2]), math.sin(self._odom[2])
        ex, ey = odom[0] - self._odom[0], odom[1] - self._odom[1]
        dx, dy = c0 * ex + s0 * ey, -s0 * ex + c0 * ey          # R(-o_psi) (o_k - o_k-1)
        dpsi = wrap_angle(odom[2] - self._odom[2])
        c, s_ = math.cos(self.s[2]), math.sin(self.s[2])
        mx, my = c * dx - s_ * dy, s_ * dx + c * dy              # R(psi) delta
        self.s[0] += mx
        self.s[1] += my
        self.s[2] += dpsi
        F = np.array([[1.0, 0.0, -my], [0.0, 1.0, mx], [0.0, 0.0, 1.0]])
        f = sp.rough_factor if rough else 1.0
        st = f * (sp.odom_sigma_m + sp.odom_sigma_per_m * math.hypot(dx, dy))
        sy = f * (sp.odom_sigma_yaw_rad + sp.odom_sigma_yaw_per_rad * abs(dpsi))
        self.P = matmul(matmul(F, self.P), F.T) + np.diag([st * st, st * st, sy * sy])

    def _expected_centre(self) -> np.ndarray:
        return matmul(_rot(-self.s[2]), np.asarray(self.map.centre) - self.s[:2])

    def _kalman(self, nu: np.ndarray, H: np.ndarray, Rm: np.ndarray) -> None:
        PH = matmul(self.P, H.T)
        S = matmul(H, PH) + Rm
        if S.shape == (1, 1):
            K = PH / S[0, 0]
        else:  # 2 x 2 in closed form
            det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
            K = matmul(PH, np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det)
        self.s = self.s + matmul(K, nu)
        self.P = self.P - matmul(K, PH.T)
        self.P = 0.5 * (self.P + self.P.T)

    def _update_wall(self, fix: WallFix) -> None:
        sp = self.spec
        zhat = self._expected_centre()
        d, th = math.hypot(*fix.centre), math.atan2(fix.centre[1], fix.centre[0])
        dr, thr = math.hypot(*zhat), math.atan2(zhat[1], zhat[0])
        lp = landmark_weight(d - dr, th - thr, sp.sigma_d_m, self.sigma_theta)
        if lp < sp.lp_lost:
            self._disagree += 1
            if self._disagree >= sp.lost_after:
                self.localised = False
                self._disagree = 0
            return
        self._disagree = 0
        psi = self.s[2]
        c, s_ = math.cos(psi), math.sin(psi)
        g = np.asarray(self.map.centre) - self.s[:2]
        H = np.zeros((2, 3))
        H[:, :2] = -np.array([[c, s_], [-s_, c]])
        H[:, 2] = matmul(np.array([[-s_, c], [-c, -s_]]), g)
        self._kalman(fix.centre - zhat, H, fix.cov / max(lp, sp.lp_min))
        self.n_wall += 1

    def _camera(self, s: np.ndarray) -> np.ndarray:
        return s[:2] + matmul(_rot(s[2]), self.o_cam)

    def _update_edge(self, bearing: float, end: np.ndarray) -> None:
        sp = self.spec
        k = self._camera(self.s)
        D = end - k
        q = dot(D, D)
        pred = math.atan2(D[1], D[0]) - self.s[2]
        nu = float(wrap_angle(bearing - pred))
        lp = landmark_weight(0.0, bearing - pred, sp.sigma_d_m, self.sigma_theta)
        psi = self.s[2]
        dk = np.array([-math.sin(psi) * self.o_cam[0] - math.cos(psi) * self.o_cam[1],
                       math.cos(psi) * self.o_cam[0] - math.sin(psi) * self.o_cam[1]])
        g = np.array([D[1] / q, -D[0] / q])  # d atan2(e - k) / d k
        H = np.array([[g[0], g[1], dot(g, dk) - 1.0]])
        self._kalman(np.array([nu]), H, np.array([[self.edge_var / max(lp, sp.lp_min)]]))
        self.n_edge += 1

    def _edges(self, colors: dict) -> list[tuple[float, np.ndarray]]:
        """(bearing, arc end) of every arc end seen in the frame."""
        out = []
        for name, blob in colors.items():
            if blob.fraction <= 0:
                continue
            for e0, e1 in self.map.ends(name):
                if math.isfinite(blob.left_rad):
                    out.append((blob.left_rad, e1))
                if math.isfinite(blob.right_rad):
                    out.append((blob.right_rad, e0))
        return out

    # ------------------------------------------------------------------ found from nothing

    def _poses_on_circle(self, fix: WallFix, phi: np.ndarray) -> np.ndarray:
        d = math.hypot(*fix.centre)
        beta = math.atan2(fix.centre[1], fix.centre[0])
        c = np.asarray(self.map.centre)
        return np.stack([c[0] + d * np.cos(phi), c[1] + d * np.sin(phi), phi + math.pi - beta], axis=-1)

    def _residuals(self, poses: np.ndarray, edges) -> np.ndarray:
        """Bearing error (rad) of every arc end seen, for each candidate pose: ``(n, m)``."""
        cs, sn = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        kx = poses[:, 0] + cs * self.o_cam[0] - sn * self.o_cam[1]
        ky = poses[:, 1] + sn * self.o_cam[0] + cs * self.o_cam[1]
        out = [wrap_angle(b - (np.arctan2(e[1] - ky, e[0] - kx) - poses[:, 2])) for b, e in edges]
        return np.stack(out, axis=1)

    def _find(self, fix: WallFix, edges) -> None:
        phi = np.radians(np.arange(0.0, 360.0, 0.5))
        res = self._residuals(self._poses_on_circle(fix, phi), edges)
        cost = np.max(np.abs(res), axis=1)
        best = int(np.argmin(cost))
        # refine: golden-section-free, a fine scan around the best
        fine = phi[best] + np.radians(np.linspace(-0.5, 0.5, 41))
        fres = self._residuals(self._poses_on_circle(fix, fine), edges)
        fcost = np.sum(fres ** 2, axis=1)
        j = int(np.argmin(fcost))
        tol = math.radians(self.spec.init_tol_deg)
        if np.max(np.abs(fres[j])) > tol:
            return
        away = np.abs(wrap_angle(phi - fine[j])) > math.radians(20.0)
        if np.any(cost[away] < tol):
            return  # another pose explains what is seen as well: look further
        self.s = self._poses_on_circle(fix, np.array([fine[j]]))[0]
        sp = self.spec
        self.P = np.diag([sp.init_sigma_m ** 2, sp.init_sigma_m ** 2, math.radians(sp.init_sigma_yaw_deg) ** 2])
        self.localised = True
        self.n_found += 1
