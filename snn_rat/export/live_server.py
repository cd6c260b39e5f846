"""A server of the Foxglove WebSocket protocol, in a thread of its own, that never makes
its publisher wait.

The protocol (``foxglove.sdk.v1``, as ``foxglove-sdk`` 0.30's server names it, and the
older ``foxglove.websocket.v1``; a client that offers neither is answered HTTP 400): on
connecting, a client gets ``serverInfo`` and one ``advertise`` of every channel (topic,
``cdr`` encoding, ROS 2 type and its ``ros2msg`` text); it sends ``subscribe`` (a
subscription id per channel id) and ``unsubscribe``; each message it subscribed to comes
as a binary frame: opcode ``0x01``, the subscription id (uint32 LE), the log time (uint64
LE, ns of robot time) and the CDR payload.  A text message that is not such a request,
and any binary message, is answered with a ``status`` message (level 2, error) and
otherwise ignored; a client that leaves is forgotten.  Frames go out uncompressed (no
``permessage-deflate``, which ``websockets`` would otherwise offer): compressing some 16
small messages a tick cost the publisher more CPU than encoding them.

**Bounded.**  :meth:`LiveServer.publish` is called from the server's own thread (by
the ``pump`` it is given, every :data:`PUMP_S` while a client subscribes, every
:data:`IDLE_S` otherwise): each client has a queue of at most ``budget_bytes`` (and
:data:`MAX_FRAMES` frames); when a slow client's queue is full its oldest frame is dropped
and counted (:attr:`ClientStats.dropped`), so a client that stops reading costs at most its
budget of memory and never the publisher's time.
Latched channels (the static transforms, the arena, the phase) keep their last message,
sent to a client when it subscribes, so a client that connects late sees them.

The server runs in the publisher process (:mod:`snn_rat.export.live_publisher`), never in
the run's.  This module imports ``websockets`` (the ``live`` extra) at
:meth:`LiveServer.start` and :func:`require_websockets`.
"""

from __future__ import annotations

import asyncio
import json
import logging
import socket
import struct
import threading
from collections import deque
from dataclasses import dataclass

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
PUMP_S = 0.02          # how often the server asks its pump for new messages (s)
IDLE_S = 0.25          # how often while no client subscribes (the latched topics wait that long)
BUDGET_BYTES = 1_000_000  # per client: the most its queue holds before the oldest is dropped
MAX_FRAMES = 2_000        # (about 6 s of the default run's stream, either way)
BATCH = 64             # frames written to a client at once
BATCH_BYTES = 64 * 1024  # and at most about this many bytes
SEND_BUFFER = 256 * 1024  # the kernel's send buffer of a client's socket: a slow client queues here, bounded
EXTRA = "live"         # the optional dependencies' name in pyproject.toml
log = logging.getLogger("snn_rat.live")


class LiveError(ValueError):
    """The live server cannot start: a bad address, a port in use, the extra missing."""


@dataclass(frozen=True)
class Channel:
    """One advertised channel: its id, topic, ROS 2 type and that type's ``ros2msg`` text."""

    id: int
    topic: str
    type: str
    schema: str
    latched: bool = False

    def advert(self) -> dict:
        return {"id": self.id, "topic": self.topic, "encoding": "cdr", "schemaName": self.type,
                "schema": self.schema, "schemaEncoding": "ros2msg"}


@dataclass
class ClientStats:
    """What one client was sent and what it lost (frames dropped from its full queue)."""

    sent: int = 0
    dropped: int = 0


class _Client:
    """A connected client: its subscriptions (channel id -> subscription id) and queue."""

    def __init__(self, ws, budget: int):
        self.ws, self.budget = ws, budget
        self.subs: dict[int, int] = {}
        self.queue: deque[bytes] = deque()
        self.bytes = 0
        self.stats = ClientStats()
        self.wake = asyncio.Event()

    def put(self, sub: int, log_ns: int, payload: bytes) -> None:
        frame = b"\x01" + struct.pack("<IQ", sub, log_ns) + payload
        self.queue.append(frame)
        self.bytes += len(frame)
        while self.bytes > self.budget or len(self.queue) > MAX_FRAMES:
            self.bytes -= len(self.queue.popleft())
            self.stats.dropped += 1
        self.wake.set()


def require_websockets() -> None:
    """Raise :class:`LiveError` saying which extra to install when ``websockets`` is missing."""
    try:
        import websockets.asyncio.server  # noqa: F401
    except ImportError:
        raise LiveError(f"--live needs the optional dependencies of snn-rat[{EXTRA}] "
                        f"(pip install 'snn-rat[{EXTRA}]' or pip install websockets)") from None


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) -> ``(host, port)``; port 0 picks a free one."""
    host, sep, port = str(text).rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise LiveError(f"--live {text!r}: expected HOST:PORT with a port from 0 to 65535, e.g. 127.0.0.1:8765")
    return host, int(port)


class LiveServer:
    """The server: :meth:`start` binds ``host:port`` (raising :class:`LiveError` naming it
    when it cannot) and serves from a daemon thread until :meth:`close`; ``pump()`` is
    called there every :data:`PUMP_S` and returns ``[(channel_id, log_ns, payload), ...]``
    to send to the clients subscribed to each channel."""

    def __init__(self, channels: list[Channel], pump=None, budget_bytes: int = BUDGET_BYTES):
        self.channels = {c.id: c for c in channels}
        self.pump = pump
        self.budget = budget_bytes
        self.clients: set[_Client] = set()
        self.left: list[ClientStats] = []
        self.latched: dict[int, tuple[int, bytes]] = {}
        self.subscribed: frozenset[int] = frozenset()  # channel ids with a subscriber (read by any thread)
        self.host, self.port = "", 0
        self._loop = self._thread = self._server = None
        self._stop = threading.Event()

    # ------------------------------------------------------------------ life

    def start(self, host: str, port: int) -> "LiveServer":
        """Bind and start serving; the bound port is :attr:`port` (a free one for 0)."""
        require_websockets()
        ready: dict = {}
        started = threading.Event()
        self._thread = threading.Thread(target=self._main, args=(host, port, ready, started),
                                        name="snn-rat-live", daemon=True)
        self._thread.start()
        started.wait()
        if "error" in ready:
            self._thread.join()
            exc = ready["error"]
            why = exc.strerror or str(exc)
            raise LiveError(f"--live {host}:{port}: cannot listen there: {why}"
                            + (f" (port {port} is in use; choose another, or :0 for a free one)"
                               if getattr(exc, "errno", None) in (98, 48, 10048) else "")) from None
        self.host, self.port = host, ready["port"]
        return self

    def _main(self, host, port, ready, started) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._run(host, port, ready, started))
        finally:
            started.set()
            loop.close()

    async def _run(self, host, port, ready, started) -> None:
        from websockets.asyncio.server import serve

        try:
            self._server = await serve(self._handle, host, port, subprotocols=list(SUBPROTOCOLS),
                                       max_size=2 ** 20, logger=log, compression=None)
        except OSError as exc:
            ready["error"] = exc
            return
        ready["port"] = self._server.sockets[0].getsockname()[1]
        started.set()
        while not self._stop.is_set():  # every PUMP_S while someone subscribes, else seldom
            await asyncio.sleep(PUMP_S if self.subscribed else IDLE_S)
            self._pump_once()
        self._pump_once()
        deadline = asyncio.get_running_loop().time() + 2.0  # what is queued, for clients that read
        while any(c.queue for c in self.clients) and asyncio.get_running_loop().time() < deadline:
            await asyncio.sleep(0.01)
        for c in self.clients:  # never sent: lost as well
            c.stats.dropped += len(c.queue)
            c.queue.clear()
        self._server.close()
        await self._server.wait_closed()

    def _pump_once(self) -> None:
        if self.pump is None:
            return
        try:
            items = self.pump()
        except Exception:  # noqa: BLE001 - a bad message must not end the run; it is logged
            log.exception("live: a message could not be encoded")
            return
        self.publish(items)

    def close(self) -> None:
        """Send what is pending, close every connection and stop the thread."""
        if self._thread is not None and self._thread.is_alive():
            self._stop.set()
            self._thread.join(timeout=10)

    # ------------------------------------------------------------------ data

    def publish(self, items) -> None:
        """Queue ``(channel_id, log_ns, payload)`` items for their subscribers; a latched
        channel's last item is kept for clients that subscribe later (server thread only)."""
        for cid, ns, payload in items:
            if self.channels[cid].latched:
                self.latched[cid] = (ns, payload)
            for c in self.clients:
                sub = c.subs.get(cid)
                if sub is not None:
                    c.put(sub, ns, payload)

    def stats(self) -> tuple[int, int, int]:
        """``(clients, frames sent, frames dropped)`` over the server's life."""
        every = self.left + [c.stats for c in self.clients]
        return len(every), sum(s.sent for s in every), sum(s.dropped for s in every)

    def _resubscribed(self) -> None:
        self.subscribed = frozenset(cid for c in self.clients for cid in c.subs)

    # ------------------------------------------------------------------ a client

    async def _handle(self, ws) -> None:
        client = _Client(ws, self.budget)
        sock = ws.transport.get_extra_info("socket") if ws.transport is not None else None
        if sock is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
            except OSError:
                pass
        await ws.send(json.dumps({"op": "serverInfo", "name": "snn-rat", "capabilities": [],
                                  "supportedEncodings": [], "metadata": {}, "sessionId": str(id(self))}))
        await ws.send(json.dumps({"op": "advertise", "channels": [c.advert() for c in self.channels.values()]}))
        self.clients.add(client)
        writer = asyncio.ensure_future(self._write(client))
        try:
            async for raw in ws:
                error = self._request(client, raw)
                if error:
                    await ws.send(json.dumps({"op": "status", "level": 2, "message": error}))
        except Exception:  # noqa: BLE001 - a connection that breaks ends that client only
            pass
        finally:
            writer.cancel()
            try:
                await writer
            except BaseException:  # noqa: BLE001 - its own end: cancelled, or the broken connection
                pass
            client.stats.dropped += len(client.queue)  # what it had not been sent yet: lost
            client.queue.clear()
            self.clients.discard(client)
            self.left.append(client.stats)
            self._resubscribed()

    async def _write(self, client: _Client) -> None:
        """Send the client's queue as it can take it, up to :data:`BATCH` frames at a time
        in one write (the write waits while the client does not read)."""
        ws = client.ws
        while True:
            await client.wake.wait()
            client.wake.clear()
            while client.queue:
                batch, size = [], 0
                while client.queue and len(batch) < BATCH and size < BATCH_BYTES:
                    frame = client.queue.popleft()
                    client.bytes -= len(frame)
                    size += len(frame)
                    batch.append(frame)
                try:
                    async with ws.send_context():  # websockets' own way to write several frames at once
                        for frame in batch:
                            ws.protocol.send_binary(frame)
                except BaseException:  # the connection broke, or the writer was stopped: never sent
                    client.stats.dropped += len(batch)
                    raise
                client.stats.sent += len(batch)

    def _request(self, client: _Client, raw) -> str | None:
        """Apply one client message; returns what was wrong with it, if anything."""
        if not isinstance(raw, str):
            return "binary client messages are not supported by this server"
        try:
            msg = json.loads(raw)
            op = msg["op"]
            if op == "subscribe":
                for s in msg["subscriptions"]:
                    sid, cid = int(s["id"]), int(s["channelId"])
                    if cid not in self.channels:
                        return f"subscribe: no channel {cid}"
                    client.subs[cid] = sid
                    if cid in self.latched:
                        client.put(sid, *self.latched[cid])
            elif op == "unsubscribe":
                gone = {int(i) for i in msg["subscriptionIds"]}
                client.subs = {c: s for c, s in client.subs.items() if s not in gone}
            else:
                return f"unsupported operation {op!r}"
        except (ValueError, KeyError, TypeError) as exc:
            return f"not a request of the Foxglove WebSocket protocol ({type(exc).__name__}: {exc})"
        finally:
            self._resubscribed()
        return None
