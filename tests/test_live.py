"""``snn-rat run --live``: the run streamed as it goes over the Foxglove WebSocket protocol.

The client here is written for the test with the ``websockets`` library (the ``live``
extra): it speaks the subprotocol the server offers, subscribes to every channel and
decodes each message with ``mcap_ros2`` from the schema the server advertised.  Without
``websockets`` the tests that need it are skipped with that reason; the CDR encoders and
the error without the extra are tested either way.
"""

from __future__ import annotations

import asyncio
import json
import math
import pickle
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from snn_rat.cli import main

try:
    import websockets
except ImportError:  # the live extra is not installed
    websockets = None

needs_live = pytest.mark.skipif(websockets is None, reason="needs the live extra: pip install 'snn-rat[live]' "
                                                           "(websockets)")
SHORT = ("phases.training.duration_s=4", "phases.test.duration_s=2", "phases.control.duration_s=2")
WALL_KEYS = ("real_time_factor", "wall_s")  # the only wall-clock values of summary.json


class Client:
    """A Foxglove WebSocket client in a thread: subscribes to every channel and keeps each
    message as ``(topic, log_ns, payload)``.  ``stall_s``: stop reading for that long once
    the first tick came (its socket's receive buffer kept small, so the server feels it)."""

    def __init__(self, port: int, stall_s: float = 0.0):
        self.port, self.stall_s = port, stall_s
        self.messages: list[tuple[str, int, bytes]] = []
        self.texts: list[dict] = []
        self.channels: dict[int, dict] = {}
        self.subprotocol = None
        self.thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self.thread.start()

    async def _main(self) -> None:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8192)
        sock.connect(("127.0.0.1", self.port))
        async with websockets.connect(f"ws://127.0.0.1:{self.port}", sock=sock, subprotocols=["foxglove.sdk.v1"],
                                      max_queue=1, max_size=None) as ws:
            self.subprotocol = ws.subprotocol
            self.info = json.loads(await ws.recv())
            adv = json.loads(await ws.recv())
            self.channels = {c["id"]: c for c in adv["channels"]}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1000 + cid, "channelId": cid}
                                                                            for cid in self.channels]}))
            stalled = self.stall_s <= 0
            try:
                async for m in ws:
                    if isinstance(m, str):
                        self.texts.append(json.loads(m))
                        continue
                    assert m[0] == 1
                    sub, ns = struct.unpack_from("<IQ", m, 1)
                    self.messages.append((self.channels[sub - 1000]["topic"], ns, m[13:]))
                    if not stalled and self.messages[-1][0] == "/odometry/truth":  # the ticks have begun
                        stalled = True
                        await asyncio.sleep(self.stall_s)  # reads nothing meanwhile
            except websockets.ConnectionClosed:
                pass

    def decoded(self, topic: str) -> list[tuple[int, object]]:
        from mcap_ros2._dynamic import generate_dynamic

        ch = next(c for c in self.channels.values() if c["topic"] == topic)
        dec = generate_dynamic(ch["schemaName"], ch["schema"])[ch["schemaName"]]
        return [(ns, dec(p)) for t, ns, p in self.messages if t == topic]


async def _rude(port: int) -> list[str]:
    """A client that sends garbage, then leaves without closing: what the server said."""
    said = []
    ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
    await ws.recv(), await ws.recv()
    for junk in ("not json", '{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999}]}',
                 '{"op": "fly"}', '{"op": "subscribe"}', b"\x01\x02"):
        await ws.send(junk)
        said.append(json.loads(await ws.recv())["message"])
    ws.transport.abort()
    return said


def _start(out: Path, *extra: str, address: str = "127.0.0.1:0") -> tuple[subprocess.Popen, int]:
    """``snn-rat run --live`` in a process of its own; returns it and the port it printed."""
    cmd = [sys.executable, "-c", "import resource, sys; from snn_rat.cli import main; rc = main(sys.argv[1:]); "
                                 "print('peak_rss_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
                                 "file=sys.stderr); sys.exit(rc)",
           "run", "--out", str(out), "--quiet", "--live", address, *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if "live: ws://" in line:
            return proc, int(line.split("ws://127.0.0.1:")[1].split()[0])
    raise AssertionError(f"no live address printed: {proc.wait()} {proc.stderr.read()}")


def _publisher_rss_kb(out: str) -> int:
    """The publisher process's peak RSS, from the run's last line about the stream."""
    from snn_rat.export.live import publisher_rss_mb

    mb = publisher_rss_mb(out)
    assert mb is not None, out[-2000:]
    return int(mb * 1024)


def _wait(cond, timeout: float = 20.0) -> None:
    deadline = time.time() + timeout
    while not cond():
        assert time.time() < deadline, "timed out"
        time.sleep(0.02)


def _sets(*items: str) -> list[str]:
    return [a for item in items for a in ("--set", item)]


def _arrays_equal(a: Path, b: Path) -> None:
    for f in sorted(a.glob("phase_*.npz")):
        with np.load(f, allow_pickle=False) as x, np.load(b / f.name, allow_pickle=False) as y:
            assert sorted(x.files) == sorted(y.files), f.name
            for k in x.files:
                assert x[k].dtype == y[k].dtype and x[k].tobytes() == y[k].tobytes(), (f.name, k)


def _summary(path: Path) -> dict:
    def strip(d):
        return {k: strip(v) if isinstance(v, dict) else v for k, v in d.items() if k not in WALL_KEYS}

    return strip(json.loads((path / "summary.json").read_text()))


@needs_live
def test_a_client_receives_the_run_as_it_goes_and_the_run_is_the_same_without_live(tmp_path):
    from snn_rat.experiment import run_experiment
    from snn_rat.results.store import load_run

    proc, port = _start(tmp_path / "live", *_sets(*SHORT))
    client = Client(port)
    said = asyncio.run(_rude(port))
    out, err = proc.communicate(timeout=600)
    client.thread.join(timeout=30)
    assert proc.returncode == 0, err
    assert client.subprotocol == "foxglove.sdk.v1"
    assert said[0].startswith("not a request of the Foxglove WebSocket protocol") and "no channel 999" in said[1]
    assert "unsupported operation 'fly'" in said[2] and "KeyError" in said[3] and "binary" in said[4]
    assert "2 clients" in out and "dropped for slow clients" in out  # what they were sent and lost, said

    run = load_run(tmp_path / "live")
    offsets = run.phase_offsets()
    truth, counts = {}, {}
    for ph in run.phases:
        v = run.phase(ph)
        for k, t in enumerate(v.t):
            ns = int(round((offsets[ph] + float(t)) * 1e9))
            truth[ns] = (v.stream("x")[k], v.stream("y")[k], v.stream("yaw")[k])
            counts[ns] = v.stream("counts")[k]
    got = client.decoded("/odometry/truth")
    assert len(got) >= 0.99 * len(truth)
    for ns, msg in got:
        x, y, yaw = truth[ns]
        p = msg.pose.pose
        assert (p.position.x, p.position.y) == (x, y)  # to the bit
        assert (p.orientation.z, p.orientation.w) == (math.sin(yaw / 2), math.cos(yaw / 2))
    spikes = client.decoded("/snn/spikes")
    assert len(spikes) >= 0.99 * len(counts)
    n = len(run.phase(run.phases[0]).names)
    assert sum(len(m.neuron_index) for _, m in spikes) > 0
    for ns, msg in spikes:
        assert np.bincount(np.array(msg.neuron_index, dtype=int), minlength=n).tolist() == counts[ns].tolist()
    topics = {t for t, _, _ in client.messages}
    assert topics >= {c["topic"] for c in client.channels.values()} - {"/snn/avoidance"}  # none in 8 s

    plain = run_experiment("associative_learning", out=tmp_path / "plain", overrides=SHORT, figures=False)
    assert _summary(plain.path) == _summary(tmp_path / "live")
    _arrays_equal(plain.path, tmp_path / "live")


@needs_live
def test_a_client_that_stops_reading_costs_no_memory_and_its_losses_are_said(tmp_path):
    """10 s without reading: the run goes on, its peak RSS within 50 MB of a run with no
    client, the dropped messages counted at the end; a client that comes late gets the
    latched topics and the ticks from then on."""
    long = _sets("phases.training.duration_s=40", "phases.test.duration_s=2", "phases.control.duration_s=2")
    proc, port = _start(tmp_path / "idle", *long)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    idle_rss = int(err.split("peak_rss_kb")[1].split()[0]) + _publisher_rss_kb(out)

    proc, port = _start(tmp_path / "stall", *long)
    slow = Client(port, stall_s=10.0)
    watch = Client(port)  # comes early and reads all
    _wait(lambda: any(t == "/odometry/truth" and ns > 2e9 for t, ns, _ in watch.messages), timeout=300)
    late = Client(port)   # comes when the run is 2 s in
    out, err = proc.communicate(timeout=600)
    for c in (slow, watch, late):
        c.thread.join(timeout=30)
    assert proc.returncode == 0, err
    rss = int(err.split("peak_rss_kb")[1].split()[0]) + _publisher_rss_kb(out)
    assert rss - idle_rss < 50_000, (rss, idle_rss)  # the run's two processes, the world's aside
    line = next(ln for ln in out.splitlines() if "dropped for slow clients" in ln)
    sent = int(line.split("clients, ")[1].split()[0])
    dropped = int(line.split("messages sent, ")[1].split()[0])
    assert "3 clients" in line and len(slow.messages) > 0
    # both came before the first tick and were offered the same messages: what the slow
    # one lacks is what the server said it dropped, and every message sent was read
    assert dropped == len(watch.messages) - len(slow.messages), line
    assert sent == len(slow.messages) + len(watch.messages) + len(late.messages), line
    late_topics = [t for t, _, _ in late.messages]
    assert {"/tf_static", "/arena", "/snn/phase"} <= set(late_topics)
    first_pose = min(ns for t, ns, _ in late.messages if t == "/odometry/truth")
    assert first_pose > 2e9  # from when it came, not from the start
    assert late_topics[:3] == ["/tf_static", "/arena", "/snn/phase"] or set(late_topics[:3]) == {
        "/tf_static", "/arena", "/snn/phase"}  # the latched ones first
    _arrays_equal(tmp_path / "idle", tmp_path / "stall")


def _server(budget_bytes: int | None = None):
    """The publisher's server on its own, in this process: it and the queue its pump reads."""
    from collections import deque

    from snn_rat.export.live import channels
    from snn_rat.export.live_server import LiveServer

    queue: deque = deque()

    def pump():
        out = []
        while queue:
            out.append(queue.popleft())
        return out

    kw = {} if budget_bytes is None else {"budget_bytes": budget_bytes}
    return LiveServer(channels(), pump=pump, **kw).start("127.0.0.1", 0), queue


@needs_live
def test_a_full_queue_drops_its_oldest_and_counts_them():
    """A client that reads nothing while 3000 messages of 1 kB are published: its queue
    never holds more than its budget, and sent + dropped is every message, the last
    ones the ones it got."""
    from snn_rat.export.live import TOPICS

    server, queue = _server(budget_bytes=100_000)
    try:
        slow = Client(server.port, stall_s=3.0)
        _wait(lambda: server.subscribed)
        cid = list(TOPICS).index("/odometry/truth") + 1
        queue.append((cid, 0, b"first"))
        _wait(lambda: slow.messages)  # it reads this one, then nothing for 3 s
        peak = 0
        for i in range(1, 3001):
            queue.append((cid, i, bytes(1000)))
            if i % 100 == 0:
                time.sleep(0.005)
                peak = max(peak, max((c.bytes for c in server.clients), default=0))
        time.sleep(4.0)
    finally:
        server.close()
    slow.thread.join(timeout=30)
    clients, sent, dropped = server.stats()
    assert peak <= 100_000
    assert sent == len(slow.messages) and sent + dropped == 3001 and dropped > 2000, (sent, dropped)
    assert [ns for _, ns, _ in slow.messages][-5:] == [2996, 2997, 2998, 2999, 3000]


@needs_live
def test_ctrl_c_stops_the_run_and_the_server_as_without_live(tmp_path):
    proc, port = _start(tmp_path / "cut", *_sets("phases.training.duration_s=60"))
    client = Client(port)
    deadline = time.time() + 120
    while not any(t == "/odometry/truth" for t, _, _ in client.messages) and time.time() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    client.thread.join(timeout=30)
    assert proc.returncode == 130, err
    assert "stopped by SIGINT" in err and "dropped for slow clients" in err
    assert not client.thread.is_alive()  # the server closed the connection
    info = json.loads((tmp_path / "cut" / "run.json").read_text())
    assert info["status"] == "interrupted"
    with socket.socket() as s:  # nothing listens there any more (as a server binds: SO_REUSEADDR)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen()


@needs_live
def test_a_port_in_use_is_an_error_naming_it_before_the_run_starts(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["run", "--out", str(tmp_path / "never"), "--live", f"127.0.0.1:{port}", *_sets(*SHORT)]) == 2
    err = capsys.readouterr().err
    assert f"127.0.0.1:{port}" in err and f"port {port} is in use" in err
    assert not (tmp_path / "never").exists()


def test_bad_addresses_and_a_missing_extra_are_errors_before_the_run(tmp_path, capsys, monkeypatch):
    assert main(["run", "--out", str(tmp_path / "a"), "--live", "nowhere", *_sets(*SHORT)]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "websockets", None)
    monkeypatch.setitem(sys.modules, "websockets.asyncio.server", None)
    assert main(["run", "--out", str(tmp_path / "b"), "--live", "127.0.0.1:0", *_sets(*SHORT)]) == 2
    assert "snn-rat[live]" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["run", "world_demo", "--out", str(tmp_path / "c"), "--live", "127.0.0.1:0"]) == 2
    assert "a 'world_demo' experiment has no closed loop to stream" in capsys.readouterr().err
    assert not any((tmp_path / d).exists() for d in "abc")


def test_the_fast_cdr_encoders_give_mcap_ros2s_bytes():
    from mcap_ros2._dynamic import serialize_dynamic

    from snn_rat.export import cdr, mcap as m
    from snn_rat.export.ros2_msgs import msgdef

    cases = [
        m.imu_message(1.25, "imu_link", [0.1, -0.2, 9.81], [0.0, 0.1, -0.2]),
        m.odometry(3.5, "base_link_truth", 0.1, -0.2, 3.0, 0.01, -0.2),
        m.tf_message(2.0, (0.1, 0.2, 0.3), (0.4, -0.5, 0.6)),
        m.scan_message(1.0, "lidar_link", np.array([-1.0, 0.0, 1.0]), [1.0, math.inf, 0.5],
                       {"range_min_m": 0.05, "range_max_m": 3.0}, 0.1),
        m.scan_message(1.0, "l", np.array([0.0]), [], {}, 0.1),
        m.image_message(1.0, "camera_link", b"\xff\xd8abc"), m.image_message(0.0, "", b""),
        m.spikes_message(1.0, ["a", "bb", "ccc"], [0, 2, 2], [1.0, 1.0, 1.0]), m.spikes_message(0.0, ["a"], [], []),
        m.weights_message(1.0, ["a->b"], [0.05]), m.weights_message(0.05, [], []),
    ]
    types = ["sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/LaserScan",
             "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CompressedImage",
             "snn_rat_msgs/msg/SpikeTrains", "snn_rat_msgs/msg/SpikeTrains", "snn_rat_msgs/msg/PlasticWeights",
             "snn_rat_msgs/msg/PlasticWeights"]
    for typ, msg in zip(types, cases):
        assert cdr.FAST[typ](msg) == serialize_dynamic(typ, msgdef(typ))[typ](msg), typ
    assert set(types) == set(cdr.FAST)
    imu = serialize_dynamic("sensor_msgs/msg/Imu", msgdef("sensor_msgs/msg/Imu"))["sensor_msgs/msg/Imu"]
    acc = np.array([[0.1, -0.2, 9.81], [1.5, 0.0, -3.0]], np.float32)
    gyr = np.array([[0.0, 0.1, -0.2], [2.0, -1.0, 0.5]], np.float32)
    for frame in ("imu_link", "", "a", "abcdefg"):  # every alignment of the doubles after the frame's name
        times = (1.25, 1.255)
        stamps = [divmod(int(round(t * 1e9)), 1_000_000_000) for t in times]
        assert cdr.imu_samples(stamps, frame, acc, gyr, m.UNKNOWN, m.ZERO9) == [
            imu(m.imu_message(t, frame, acc[j].tolist(), gyr[j].tolist())) for j, t in enumerate(times)], frame


try:
    import foxglove
except ImportError:  # the live extra is not installed
    foxglove = None

needs_sdk = pytest.mark.skipif(websockets is None or foxglove is None,
                               reason="needs the live extra: pip install 'snn-rat[live]' (foxglove-sdk, websockets)")


@needs_sdk
def test_the_server_speaks_as_foxglove_sdks_own_server():
    """The same channel and message through foxglove-sdk 0.30's server and through ours:
    the same advertisement of the channel and the same message frame to the client."""
    from snn_rat.export import cdr, mcap as m
    from snn_rat.export.live import TOPICS
    from snn_rat.export.ros2_msgs import msgdef

    typ = TOPICS["/odometry/truth"]
    payload = cdr.encoder(typ)(m.odometry(1.5, "base_link_truth", 0.25, -0.5, 1.0, 0.1, 0.2))
    sdk = foxglove.start_server(host="127.0.0.1", port=0)
    try:
        ch = foxglove.Channel("/odometry/truth", message_encoding="cdr",
                              schema=foxglove.Schema(name=typ, encoding="ros2msg", data=msgdef(typ).encode()))
        theirs = Client(sdk.port)
        _wait(ch.has_sinks)
        ch.log(payload, log_time=1_500_000_000)
        _wait(lambda: theirs.messages)
    finally:
        sdk.stop()
    server, queue = _server()
    try:
        ours = Client(server.port)
        _wait(lambda: server.subscribed)
        queue.append((list(TOPICS).index("/odometry/truth") + 1, 1_500_000_000, payload))
        _wait(lambda: ours.messages)
    finally:
        server.close()
    assert ours.subprotocol == theirs.subprotocol == "foxglove.sdk.v1"
    assert theirs.messages == [("/odometry/truth", 1_500_000_000, payload)] == ours.messages
    def advert(client):
        c = next(c for c in client.channels.values() if c["topic"] == "/odometry/truth")
        return {k: c.get(k) for k in ("topic", "encoding", "schemaName", "schemaEncoding", "schema")}
    assert advert(ours) == advert(theirs)
    assert ours.info["op"] == theirs.info["op"] == "serverInfo"


@needs_sdk
def test_the_shipped_layout_is_the_one_the_sdk_builds():
    from snn_rat.export.live_layout import LAYOUT_FILE, layout_text

    path = Path(__file__).resolve().parents[1] / LAYOUT_FILE
    assert path.read_text() == layout_text(), "rewrite it: python -m snn_rat.export.live_layout"
    text = path.read_text()
    for topic in ("/arena", "/scan", "/odometry/truth", "/camera/image/compressed", "/snn/spikes.neuron_index[:]",
                  "/snn/weights.weights[:]"):
        assert topic in text


def test_the_loop_side_never_waits_and_never_raises():
    """The run's side of the stream against a publisher that reads nothing: a control
    message waits in order and the ticks behind it are dropped and counted; a tick too
    large or that cannot be pickled is dropped and counted; a publisher whose end closed
    ends the stream, not the run."""
    from snn_rat.export import live

    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    mine.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 64 * 1024)
    mine.setblocking(False)
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        stream = live.LiveStream(mine, proc, "127.0.0.1", 0)
        n = 0
        while stream.ticks_dropped == 0:  # fill the pair: the publisher reads nothing
            stream._send_tick(live.TickValues(t=float(n), counts=np.zeros(16), weights=np.zeros(1000)))
            n += 1
        t0 = time.perf_counter()
        stream._control(("phase", {"names": ("a",), "labels": []}))
        assert time.perf_counter() - t0 < 0.5 and len(stream._pending) == 1  # queued, not waited for
        dropped = stream.ticks_dropped
        stream._send_tick(live.TickValues(t=-1.0))
        assert stream.ticks_dropped == dropped + 1  # behind the control message: dropped
        theirs.setblocking(False)
        got = []
        while True:
            try:
                got.append(pickle.loads(theirs.recv(1 << 20)))
            except BlockingIOError:
                break
        stream._send_tick(live.TickValues(t=-2.0))  # room again: the control message goes first, then the tick
        while True:
            try:
                got.append(pickle.loads(theirs.recv(1 << 20)))
            except BlockingIOError:
                break
        assert [m[0] for m in got[-2:]] == ["phase", "tick"] and got[-1][1].t == -2.0
        assert [m[1].t for m in got[:-2]] == [float(i) for i in range(len(got) - 2)]  # in order, none lost unsaid
        assert len(got) - 2 + (stream.ticks_dropped - 1) == n  # every tick sent or counted
        dropped = stream.ticks_dropped
        stream._send_tick(live.TickValues(t=0.0, cam=(0.0, bytes(live.MAX_MESSAGE + 1))))  # too large
        stream._send_tick(live.TickValues(t=0.0, event={"f": lambda: None}))               # cannot be pickled
        assert stream.ticks_dropped == dropped + 2 and not stream.publisher_gone
        theirs.close()
        stream._send_tick(live.TickValues(t=1.0))
        stream._control(("phase", {}))
        assert stream.publisher_gone
    finally:
        proc.kill()
        proc.wait()
        mine.close()


@needs_live
def test_a_client_that_leaves_has_every_message_sent_or_dropped():
    """A client that reads a few messages and vanishes while the server publishes:
    every message offered to it is counted, as sent or as dropped."""
    server, queue = _server()

    async def rude():
        ws = await websockets.connect(f"ws://127.0.0.1:{server.port}", subprotocols=["foxglove.sdk.v1"],
                                      max_size=None)
        await ws.recv()
        adv = json.loads(await ws.recv())
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]}
                                                                        for c in adv["channels"]]}))
        for _ in range(5):
            await ws.recv()
        ws.transport.abort()

    try:
        from snn_rat.export.live import TOPICS

        cid = list(TOPICS).index("/odometry/truth") + 1
        thread = threading.Thread(target=lambda: asyncio.run(rude()), daemon=True)
        thread.start()
        _wait(lambda: server.subscribed)
        for i in range(3000):
            queue.append((cid, i, bytes(2000)))
            if i % 50 == 0:
                time.sleep(0.002)
        thread.join(timeout=30)
        _wait(lambda: not server.clients)
    finally:
        server.close()
    clients, sent, dropped = server.stats()
    assert clients == 1 and sent >= 5 and sent + dropped == 3000, (sent, dropped)
