"""Watch a run while it runs: ``snn-rat run ... --live [HOST:PORT]`` streams the closed
loop to Foxglove (or any client of the Foxglove WebSocket protocol) as it goes.

The topics and their ROS 2 types are those of the MCAP export
(:data:`snn_rat.export.mcap.TOPICS`, built by the same functions), stamped with robot time
on the export's time base (the phases laid one after another from ``t = 0``, as
:meth:`snn_rat.results.store.Run.phase_offsets` lays them), plus two of the live stream's
own: ``/snn/phase`` (``snn_rat_msgs/msg/Phase``, at each phase's start) and
``/snn/avoidance`` (``snn_rat_msgs/msg/Avoidance``, at each avoidance's onset).  Two
differences from the file, both because the loop sees a tick's spikes as counts: the
spikes of tick ``k`` come at tick ``k + 1``, each spike at its tick's stamp (the counts
per neuron are the run's, bit for bit; the exact times are in the saved run), and the
twist of each odometry is the difference of the last two ticks.

**The loop never waits, and shares no interpreter with the stream.**  The encoding and
the server run in a process of their own, the publisher
(:mod:`snn_rat.export.live_publisher`: its
:class:`~snn_rat.export.live_publisher.LiveEncoder` and
:class:`~snn_rat.export.live_server.LiveServer`).  :class:`LiveStream` is what the loop
calls (:meth:`~LiveStream.phase_start`, :meth:`~LiveStream.tick`,
:meth:`~LiveStream.phase_end`); with no client subscribed a tick costs a few comparisons
and one non-blocking ``recv``; with one, the loop pickles the tick's values (a few kB) and
hands them to the publisher through a ``SOCK_SEQPACKET`` socket pair with a non-blocking
``send``: when the socket's buffer is full (the publisher fell behind) the tick is dropped
and counted, never waited for.  The publisher encodes (:mod:`snn_rat.export.cdr`) and
hands each message to each client's bounded queue.  Nothing here is read by the loop's
decisions, so a run's files are the same with and without ``--live``.
"""

from __future__ import annotations

import errno
import math
import os
import pickle
import socket
import subprocess
import sys
import time
from collections import deque

from .live_server import Channel, LiveError, parse_address, require_websockets
from .mcap import TOPICS as MCAP_TOPICS, arena_markers, header, sensor_links, transform
from .ros2_msgs import msgdef

TOPICS = {**MCAP_TOPICS, "/snn/phase": "snn_rat_msgs/msg/Phase", "/snn/avoidance": "snn_rat_msgs/msg/Avoidance"}
LATCHED = ("/tf_static", "/arena", "/snn/phase")
SOCKET_BUFFER = 1024 * 1024  # the pair's buffers: ticks waiting for the publisher (the kernel may clamp it)
MAX_MESSAGE = 192 * 1024     # the largest message sent (a tick is about 5 kB); fits a pair that a stock kernel clamps
GONE = (errno.EPIPE, errno.ECONNRESET, errno.EBADF, errno.ENOTCONN)  # the publisher's end closed
START_S = 60.0    # the longest the publisher may take to start and bind
CLOSE_S = 15.0    # and to send what is queued and stop, in all
DEFAULT_ADDRESS = "127.0.0.1:8765"


def log_ns(t: float) -> int:
    """Robot time ``t`` (s) as a message's log time (ns)."""
    return int(round(t * 1e9))


def channels() -> list[Channel]:
    """The stream's channels, numbered from 1 in :data:`TOPICS`'s order (both processes)."""
    return [Channel(i + 1, topic, typ, msgdef(typ), topic in LATCHED) for i, (topic, typ) in enumerate(TOPICS.items())]


class TickValues:
    """One tick as the loop saw it (pickled to the publisher, encoded there)."""

    __slots__ = ("t", "t0", "truth", "odom", "pose", "prev", "weights", "counts", "t_prev", "imu", "scan",
                 "cam", "event")

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw.get(k))

    def __reduce__(self):
        return _snap, tuple(getattr(self, k) for k in self.__slots__)


def _snap(*values) -> TickValues:
    return TickValues(**dict(zip(TickValues.__slots__, values)))


class LiveStream:
    """The loop's side of the live stream: what it was shown, sent to the publisher.

    Made by :func:`start_live`, which starts the publisher and waits until it listens;
    :meth:`close` stops it and says what was streamed.  The run's own values are only
    read here."""

    def __init__(self, conn: socket.socket, proc: subprocess.Popen, host: str, port: int):
        self.conn, self.proc = conn, proc
        self.host, self.port = host, port
        self.ticks_dropped = 0         # ticks not sent: the publisher's socket was full
        self.publisher_gone = False    # the publisher ended before close(): nothing more is sent
        self.subscribed = False        # some client subscribes to some channel (the publisher says)
        self.publisher_rss_kb = 0      # the publisher's peak RSS and CPU time, known after close()
        self.publisher_cpu_s = 0.0
        self.offset = 0.0  # the phase's start on the run's time base (s)
        self._phase: dict = {}
        self._times: list[float] = []  # the phase's first two tick times
        self._tl = 0.0                 # and its last
        self._last = None              # the previous tick's (t, truth, pose)
        self._seen = (-math.inf, -math.inf)  # the last scan's and frame's times
        self._closed = ""
        self._pending: deque[bytes] = deque()  # control messages not yet sent, in order

    # ------------------------------------------------------------------ the run's side

    def begin(self, config: dict) -> None:
        """The run's resolved config (``arena``, ``robot``, ``urdf``, as ``config.json``
        holds them): the sensors' frames and ``/tf_static``."""
        robot = config.get("robot", {})
        links = sensor_links(robot, str(config.get("urdf", "")))
        frames = {"lidar": links[0][0], "camera": links[1][0], "imu": links[2][0]}
        self._control(("begin", frames, robot.get("lidar", {})))
        self.arena = config.get("arena", {})
        self._latch("/tf_static", 0.0,
                    {"transforms": [transform(0.0, "base_link", link, x, y, 0.0, z) for link, (x, y, z) in links]})

    def phase_start(self, name: str, duration_s: float, names, labels, bumpers: bool, vibration: bool,
                    plasticity: bool) -> None:
        """A phase starts, its circuit's neuron ``names`` and plastic ``labels`` in order
        (its ``/arena`` and ``/snn/phase`` go out with its first tick)."""
        self._phase = {"name": name, "duration_s": float(duration_s), "names": tuple(names), "labels": list(labels),
                       "bumpers": bool(bumpers),
                       "vibration": bool(vibration), "plasticity": bool(plasticity)}
        self._times, self._last, self._seen = [], None, (-math.inf, -math.inf)
        self._control(("phase", self._phase))

    def tick(self, k: int, obs, ticks: dict, weights, counts_prev, sensors=None, event: dict | None = None) -> None:
        """Tick ``k`` of the phase, as recorded in ``ticks`` (row ``k``), with the
        observation it read, the plastic ``weights`` after it, the spike counts of tick
        ``k - 1`` (``None`` at ``k = 0``), the run's sensor recorder (its JPEG of a new frame
        is reused) and the avoidance it started, if any."""
        tp = float(ticks["t"][k])
        if len(self._times) < 2:
            self._times.append(tp)
        t = self.offset + tp
        if k == 0:
            self._phase_messages(t)
        truth = (float(ticks["x"][k]), float(ticks["y"][k]), float(ticks["yaw"][k]))
        pose = (float(ticks["pose_x"][k]), float(ticks["pose_y"][k]), float(ticks["pose_yaw"][k]))
        last, self._last = self._last, (t, truth, pose)
        scan, cam = obs.lidar, obs.camera
        new_scan, new_cam = scan.t > self._seen[0], cam.t > self._seen[1]
        self._seen = (max(scan.t, self._seen[0]), max(cam.t, self._seen[1]))
        self._tl = tp
        self._hear()
        if not self.subscribed:
            return
        jpeg = None
        if new_cam:
            rec = sensors
            jpeg = rec.frames[-1] if rec is not None and rec.camera_t and rec.camera_t[-1] == cam.t else cam.image
        snap = TickValues(t=t, t0=self.offset, truth=truth, pose=pose, prev=last, weights=weights, counts=counts_prev,
                     odom=(float(ticks["odom_x"][k]), float(ticks["odom_y"][k]), float(ticks["odom_yaw"][k])),
                     t_prev=last[0] if last else None, imu=(obs.imu.t, obs.imu.accel, obs.imu.gyro),
                     scan=(scan.t, scan.ranges, scan.angles) if new_scan else None,
                     cam=(cam.t, jpeg) if new_cam else None, event=event)
        self._send_tick(snap)

    def phase_end(self, counts_last, last_obs=None) -> None:
        """The phase ended: the spikes of its last tick (``None``: not known, a hard stop),
        the IMU samples of the step after it (``last_obs``; a whole phase only); the next
        phase starts where this one ended on the run's time base."""
        if self._times and self.subscribed:
            t_last = self._last[0]
            imu = (last_obs.imu.t, last_obs.imu.accel, last_obs.imu.gyro) if last_obs is not None else None
            self._send_tick(TickValues(t0=self.offset, counts=counts_last, t_prev=t_last, imu=imu))
        if self._times:
            step = self._times[1] - self._times[0] if len(self._times) > 1 else 0.0
            self.offset += float(self._tl + step)
        self._times = []

    def _latch(self, topic: str, t: float, msg: dict) -> None:
        self._control(("latch", topic, log_ns(t), msg))

    def _phase_messages(self, t: float) -> None:
        p = self._phase
        self._latch("/arena", t, arena_markers(self.arena, t, p.get("bumpers", True)))
        self._latch("/snn/phase", t, {"header": header(t, ""), "name": p.get("name", ""),
                                      "duration_s": p.get("duration_s", 0.0), "bumpers": p.get("bumpers", True),
                                      "vibration": p.get("vibration", True), "plasticity": p.get("plasticity", False)})

    # ------------------------------------------------------------------ the pair of sockets

    def _send_tick(self, snap: TickValues) -> None:
        """A tick for the publisher, never waited for: dropped and counted if the pair is
        full, if a control message still waits to go (it must go first), if it is larger
        than :data:`MAX_MESSAGE` or cannot be pickled."""
        if self.publisher_gone:
            return
        if not self._flush():
            self.ticks_dropped += 1
            return
        try:
            data = pickle.dumps(("tick", snap), protocol=5)
        except Exception:  # noqa: BLE001 - the stream must not end the run
            self.ticks_dropped += 1
            return
        if len(data) > MAX_MESSAGE:
            self.ticks_dropped += 1
            return
        self._send(data, count=True)

    def _control(self, op: tuple) -> None:
        """A message every later tick depends on (the frames, a phase, a latched topic):
        queued in order and sent as soon as the pair has room, never waited for; ticks
        wait behind it (dropped and counted meanwhile)."""
        if self.publisher_gone:
            return
        data = pickle.dumps(op, protocol=5)
        if len(data) > MAX_MESSAGE:
            raise ValueError(f"--live: a {op[0]!r} message of {len(data)} bytes is over {MAX_MESSAGE}")
        self._pending.append(data)
        self._flush()

    def _flush(self) -> bool:
        """Send the queued control messages; whether none is left."""
        while self._pending and not self.publisher_gone:
            if not self._send(self._pending[0], count=False):
                return False
            self._pending.popleft()
        return not self._pending

    def _send(self, data: bytes, count: bool) -> bool:
        """One message without waiting: whether it went (a full pair: no; the publisher
        gone, its end closed: no, and nothing is sent again)."""
        try:
            self.conn.send(data)
            return True
        except BlockingIOError:
            if count:
                self.ticks_dropped += 1
            return False
        except OSError as exc:
            if exc.errno in GONE:
                self.publisher_gone = True
            elif count:
                self.ticks_dropped += 1
            return False

    def _hear(self) -> None:
        """What the publisher said since (whether a client subscribes), without waiting."""
        while not self.publisher_gone:
            try:
                data = self.conn.recv(4096)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                self.publisher_gone = True
                return
            msg = pickle.loads(data)
            if msg[0] == "subs":
                self.subscribed = bool(msg[1])

    # ------------------------------------------------------------------ start and end

    @property
    def url(self) -> str:
        """Where the server listens, as a client opens it (``ws://127.0.0.1:8765``)."""
        host = self.host
        return f"ws://{'[' + host + ']' if ':' in host else host}:{self.port}"

    def close(self) -> str:
        """Stop the publisher (it sends what is queued first) and say what was streamed;
        a publisher that has not answered within :data:`CLOSE_S` is killed."""
        if self._closed:
            return self._closed
        clients = sent = dropped = None
        deadline = time.monotonic() + CLOSE_S  # the run is over: waiting for the publisher is allowed now
        try:
            if not self.publisher_gone:
                self.conn.settimeout(max(0.1, deadline - time.monotonic()))
                for data in list(self._pending) + [pickle.dumps(("close",), protocol=5)]:
                    self.conn.send(data)
                self._pending.clear()
                while True:
                    self.conn.settimeout(max(0.1, deadline - time.monotonic()))
                    data = self.conn.recv(4096)
                    if not data:
                        break
                    msg = pickle.loads(data)
                    if msg[0] == "stats":
                        clients, sent, dropped, self.publisher_rss_kb, self.publisher_cpu_s = msg[1:]
                        break
        except OSError:
            pass
        finally:
            self.conn.close()
            reap(self.proc, max(0.1, deadline - time.monotonic()))
        where = f"live {self.host}:{self.port}"
        behind = f"; {self.ticks_dropped} ticks not streamed (the publisher fell behind)" if self.ticks_dropped else ""
        if clients is None:
            self._closed = (f"{where}: the publisher process ended early (exit {self.proc.returncode}); "
                            f"the run went on without it{behind}")
        else:
            self._closed = (f"{where}: {clients} client{'s' if clients != 1 else ''}, {sent} messages sent, "
                            f"{dropped} dropped for slow clients{behind}; publisher peak RSS "
                            f"{self.publisher_rss_kb / 1024:.1f} MB, CPU {self.publisher_cpu_s:.1f} s")
        return self._closed


def reap(proc: subprocess.Popen, timeout_s: float) -> None:
    """Wait up to ``timeout_s`` for ``proc`` to end, then kill it and wait (a child never
    outlives the run, and none is left a zombie)."""
    try:
        if timeout_s > 0:
            proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pass
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def publisher_rss_mb(text: str) -> float | None:
    """The publisher's peak RSS (MB) from a run's last live line (:meth:`LiveStream.close`),
    or None when ``text`` has none."""
    marker = "publisher peak RSS "
    line = next((ln for ln in text.splitlines() if marker in ln), None)
    return float(line.split(marker)[1].split()[0]) if line is not None else None


def start_live(address: str = DEFAULT_ADDRESS, budget_bytes: int | None = None) -> LiveStream:
    """A :class:`LiveStream` with its publisher listening on ``address`` (``HOST:PORT``;
    port 0 picks a free one, :attr:`LiveStream.port` says which); raises
    :class:`~snn_rat.export.live_server.LiveError` naming the address when it cannot (a
    bad address, a port in use, the ``live`` extra missing), before anything runs."""
    host, port = parse_address(address)
    require_websockets()
    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    for s in (mine, theirs):
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
        except OSError:
            pass
    cmd = [sys.executable, "-m", "snn_rat.export.live_publisher", str(theirs.fileno()), host, str(port),
           str(budget_bytes or 0)]
    proc = subprocess.Popen(cmd, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})  # a session of its own: no terminal's
    # Ctrl-C or a job's SIGTERM reaches it; the run stops it, and it ends by itself when the run's end closes
    theirs.close()
    mine.settimeout(START_S)
    try:
        data = mine.recv(4096)
    except OSError:
        data = b""
    except BaseException:  # Ctrl-C while it starts: it goes too
        mine.close()
        reap(proc, 0.0)
        raise
    msg = pickle.loads(data) if data else None
    if msg is None or msg[0] != "ready":
        mine.close()
        reap(proc, CLOSE_S)
        raise LiveError(msg[1] if msg is not None else
                        f"--live {host}:{port}: the publisher process did not start (exit {proc.returncode}; "
                        "its error is above)")
    mine.setblocking(False)
    return LiveStream(mine, proc, host, int(msg[1]))
