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
meanwhile, in order (:meth:`~snn_rat.export.live.LiveEncoder.apply`; it never waits in a
read, so that a send of the loop wakes no process), tells the loop when the first client
subscribes and when the last one leaves (``("subs", bool)``), and on ``("close",)``
sends what is queued, closes every connection and answers ``("stats", clients, sent,
dropped, peak_rss_kb, cpu_s)``.  It runs in a session of its own and ignores SIGINT (Ctrl-C
stops the run, and the run stops it), and ends by itself when the run's end of the pair
closes.  A message it cannot encode is logged and lost alone.
"""

from __future__ import annotations

import os
import pickle
import resource
import signal
import socket
import sys
import time
from collections import deque

from .live import LiveEncoder
from .live_server import BUDGET_BYTES, LiveError, LiveServer, log

POLL_S = 0.02  # the publisher reads what the loop sent every POLL_S (s): the loop's sends never wake it
NICE = 10      # the publisher's niceness (os.nice): below the run's processes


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
