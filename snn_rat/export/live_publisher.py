"""The live stream's publisher: a process of its own that encodes what the loop sends and
serves it over the Foxglove WebSocket protocol, so that the run's process spends on the
stream only the pickling and one non-blocking ``send`` a tick.

Started by :func:`snn_rat.export.live.start_live` as
``python -m snn_rat.export.live_publisher FD HOST PORT BUDGET``: ``FD`` is its end of a
``SOCK_SEQPACKET`` socket pair (each message one pickled tuple), ``BUDGET`` each client's
queue in bytes (0: :data:`~snn_rat.export.live_server.BUDGET_BYTES`).  It answers
``("ready", port)`` once it listens, or ``("error", message)`` when it cannot (the message
names the address); then, at niceness :data:`NICE` (below the run's processes, so that it
takes only the CPU they leave), every :data:`POLL_S` it applies the messages the loop sent
meanwhile, in order (:meth:`LiveEncoder.apply`; it never waits in a
read, so that a send of the loop wakes no process), tells the loop when the first client
subscribes and when the last one leaves (``("subs", bool)``), and on ``("close",)``
sends what is queued, closes every connection and answers ``("stats", clients, sent,
dropped, peak_rss_kb, cpu_s)``.  It runs in a session of its own and ignores SIGINT (Ctrl-C
stops the run, and the run stops it), and ends by itself when the run's end of the pair
closes.  A message it cannot encode is logged and lost alone.
"""

from __future__ import annotations

import math
import os
import pickle
import resource
import signal
import socket
import sys
import time
from collections import deque

import numpy as np

from ..core.angles import wrap_angle
from . import cdr
from .live import TOPICS, TickValues, channels, log_ns
from .live_server import BUDGET_BYTES, LiveError, LiveServer, log
from .mcap import UNKNOWN, ZERO9, header, image_message, odometry, scan_message, spikes_message, tf_message, \
    weights_message

POLL_S = 0.02  # the publisher reads what the loop sent every POLL_S (s): the loop's sends never wake it
NICE = 10      # the publisher's niceness (os.nice): below the run's processes


class LiveEncoder:
    """The publisher's side: the messages of each thing the loop sent, CDR-encoded, as
    ``(channel_id, log_ns, payload)`` for the channels someone subscribes to."""

    def __init__(self):
        self.channels = channels()
        self.ids = {c.topic: c.id for c in self.channels}
        self.enc = {topic: cdr.encoder(typ) for topic, typ in TOPICS.items()}
        self.frames = {"lidar": "lidar_link", "camera": "camera_link", "imu": "imu_link"}
        self.lidar_cfg: dict = {}
        self.phase: dict = {}

    def apply(self, op: tuple, subs) -> list[tuple[int, int, bytes]]:
        """One message from the loop (``begin``, ``phase``, ``latch``, ``tick``) -> its
        messages on the channels in ``subs`` (a latched topic's always: it is kept for
        clients that come later)."""
        kind = op[0]
        out: list = []
        if kind == "tick":
            self._encode(op[1], subs, out)
        elif kind == "latch":
            _, topic, ns, msg = op
            out.append((self.ids[topic], ns, self.enc[topic](msg)))
        elif kind == "phase":
            self.phase = op[1]
        elif kind == "begin":
            self.frames, self.lidar_cfg = op[1], op[2]
        return out

    def _encode(self, s: TickValues, subs, out: list) -> None:
        """The messages of one queued tick, in the MCAP file's order: the IMU samples, the
        scan and the frame, the transforms and odometries, the last tick's spikes, the
        weights, the avoidance."""
        ids, enc, frames = self.ids, self.enc, self.frames

        def emit(topic, t, msg):
            out.append((ids[topic], log_ns(t), enc[topic](msg)))

        if s.imu is not None and ids["/imu"] in subs:
            it, acc, gyr = s.imu  # as the run records them: float32
            acc, gyr = np.asarray(acc, np.float32).reshape(-1, 3), np.asarray(gyr, np.float32).reshape(-1, 3)
            ns = [log_ns(s.t0 + float(x)) for x in it]
            payloads = cdr.imu_samples([divmod(n, 1_000_000_000) for n in ns], frames["imu"], acc, gyr, UNKNOWN, ZERO9)
            out.extend((ids["/imu"], n, p) for n, p in zip(ns, payloads))
        if s.scan is not None and ids["/scan"] in subs:
            ts = s.t0 + float(s.scan[0])
            emit("/scan", ts, scan_message(ts, frames["lidar"], s.scan[2], np.asarray(s.scan[1], np.float32).tolist(),
                                           self.lidar_cfg, float(self.lidar_cfg.get("period_s", 0.1))))
        if s.cam is not None and ids["/camera/image/compressed"] in subs:
            ts, data = s.t0 + float(s.cam[0]), s.cam[1]
            if not isinstance(data, bytes):
                from ..perception.color import encode_jpeg

                data = encode_jpeg(data, 90)
            emit("/camera/image/compressed", ts, image_message(ts, frames["camera"], data))
        if s.truth is not None:
            self._pose_messages(s, subs, emit)
        names = self.phase.get("names", ())
        if s.counts is not None and ids["/snn/spikes"] in subs:
            idx = np.repeat(np.arange(len(s.counts)), np.asarray(s.counts).astype(np.int64)).tolist()
            emit("/snn/spikes", s.t_prev, spikes_message(s.t_prev, names, idx, [s.t_prev] * len(idx)))
        if s.weights is not None and ids["/snn/weights"] in subs:
            emit("/snn/weights", s.t, weights_message(s.t, list(self.phase.get("labels", ())), s.weights.tolist()))
        if s.event is not None and ids["/snn/avoidance"] in subs:
            ev = s.event
            emit("/snn/avoidance", s.t, {"header": header(s.t, ""), "phase": str(ev.get("phase", "")),
                                         "cause": str(ev.get("cause", "")), "x": float(ev["x"]), "y": float(ev["y"]),
                                         "yaw": float(ev["yaw"]), "motion_spikes": int(ev.get("motion_spikes", 0))})

    def _pose_messages(self, s: TickValues, subs, emit) -> None:
        """``/tf`` and both odometries of a tick, each twist from the tick before."""
        period = s.t - s.prev[0] if s.prev else 0.0
        t = s.t
        if self.ids["/tf"] in subs:
            emit("/tf", t, tf_message(t, s.odom, s.pose))
        for topic, child, now, before in (("/odometry/estimate", "base_link", s.pose, s.prev and s.prev[2]),
                                          ("/odometry/truth", "base_link_truth", s.truth, s.prev and s.prev[1])):
            if self.ids[topic] not in subs:
                continue
            v = w = 0.0
            if before and period > 0:
                x, y, yaw = now
                dx, dy = x - before[0], y - before[1]
                v = (dx * math.cos(yaw) + dy * math.sin(yaw)) / period
                w = wrap_angle(yaw - before[2]) / period
            emit(topic, t, odometry(t, child, *now, v, w))


def _drain(conn: socket.socket, buf: bytearray, view: memoryview, encoder: LiveEncoder, pending, server) -> bool:
    """Apply everything the loop has sent; False when it said ``close`` or went."""
    while True:
        try:
            n = conn.recv_into(buf)
        except BlockingIOError:
            return True
        except OSError:
            return False
        if n == 0:  # the run's end closed: it ended without a word
            return False
        try:
            op = pickle.loads(view[:n])
            if op[0] == "close":
                return False
            pending.extend(encoder.apply(op, server.subscribed))
        except Exception:  # noqa: BLE001 - one bad message loses itself, not the stream
            log.exception("live: a message from the run could not be encoded")


def serve(conn: socket.socket, host: str, port: int, budget: int) -> int:
    """Serve until the loop says ``close`` or goes; returns the exit status."""
    def say(*msg) -> None:  # rare and small: may wait a moment for room
        conn.settimeout(5.0)
        try:
            conn.send(pickle.dumps(msg, protocol=5))
        finally:
            conn.setblocking(False)

    encoder = LiveEncoder()
    pending: deque = deque()

    def pump() -> list:
        out = []
        while pending:
            out.append(pending.popleft())
        return out

    server = LiveServer(encoder.channels, pump=pump, budget_bytes=budget or BUDGET_BYTES)
    try:
        server.start(host, port)
    except LiveError as exc:
        say("error", str(exc))
        return 2
    say("ready", server.port)
    try:
        os.nice(NICE)  # below the loop's processes: the stream takes what CPU they leave
    except OSError:
        pass
    conn.setblocking(False)
    buf = bytearray(1 << 22)
    view = memoryview(buf)
    told = False
    try:
        while _drain(conn, buf, view, encoder, pending, server):
            subs = bool(server.subscribed)
            if subs != told:
                try:
                    say("subs", subs)
                except OSError:  # the run's end closed
                    break
                told = subs
            time.sleep(POLL_S)
    finally:
        server.close()
    clients, sent, dropped = server.stats()
    try:
        use = resource.getrusage(resource.RUSAGE_SELF)
        say("stats", clients, sent, dropped, use.ru_maxrss, use.ru_utime + use.ru_stime)
    except OSError:
        pass
    return 0


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd, host, port, budget = int(argv[0]), argv[1], int(argv[2]), int(argv[3])
    with socket.socket(fileno=fd) as conn:
        return serve(conn, host, port, budget)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
