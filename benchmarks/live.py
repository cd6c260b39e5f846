"""What ``snn-rat run --live`` costs a run: the real-time factor and the peak memory of the
same run without ``--live``, with ``--live`` and no client, with a client that reads
everything and with one that stops reading for ``--stall`` seconds, interleaved run by
run on one machine, printed side by side (medians over ``--runs``).

    python benchmarks/live.py --runs 5 --training 40 [--out docs/results/live.md]

Each run is ``snn-rat run`` in a process of its own (seed 0 of the default experiment,
``--training`` s of training and 2 s each of test and control, no figures drawn by the
timing: the real-time factor is the run's own, from its ``summary.json``).  The peak RSS
is the run's process's (``ru_maxrss``) plus, with ``--live``, the publisher process's (as
its last line says), the world's process aside.  The CPU time is given for each apart
(user + system): the run's process, where the loop is, and the publisher, which encodes
and serves; on a machine shared with other work the run's CPU time says what ``--live``
costs the loop more steadily than the real-time factor does.  ``--out FILE.md`` also
writes what is printed, headed by the command and the commit.  Needs the ``live`` extra.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from report import Tee, check_new, write_markdown

from snn_rat.export.live import publisher_rss_mb

WRAP = ("import resource, sys; from snn_rat.cli import main; rc = main(sys.argv[1:]); "
        "u = resource.getrusage(resource.RUSAGE_SELF); "
        "print('peak_rss_kb', u.ru_maxrss, 'cpu_s', u.ru_utime + u.ru_stime, file=sys.stderr); sys.exit(rc)")
MODES = ("without --live", "--live, no client", "--live, a client", "--live, a stalled client")


def reader(port: int, stall_s: float, got: list) -> threading.Thread:
    """A client of the Foxglove WebSocket protocol subscribed to every channel, counting
    the messages it reads into ``got[0]``; ``stall_s`` > 0: it reads nothing for that long
    after its first message (its receive buffer small, so that the server feels it)."""
    import websockets

    async def run():
        sock = socket.socket()
        if stall_s > 0:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8192)
        sock.connect(("127.0.0.1", port))
        async with websockets.connect(f"ws://127.0.0.1:{port}", sock=sock, subprotocols=["foxglove.sdk.v1"],
                                      max_queue=1, max_size=None) as ws:
            await ws.recv()
            adv = json.loads(await ws.recv())
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c["id"], "channelId": c["id"]}
                                                                            for c in adv["channels"]]}))
            try:
                async for m in ws:
                    if isinstance(m, bytes):
                        got[0] += 1
                        if stall_s > 0 and got[0] == 20:  # the ticks have begun
                            await asyncio.sleep(stall_s)  # reads nothing meanwhile
            except websockets.ConnectionClosed:
                pass

    t = threading.Thread(target=lambda: asyncio.run(run()), daemon=True)
    t.start()
    return t


def one_run(mode: str, out: Path, sets: list[str], stall_s: float) -> dict:
    """One run in ``mode``: its real-time factor, peak RSS (MB), messages read, the live line."""
    cmd = [sys.executable, "-c", WRAP, "run", "--out", str(out), "--quiet", *sets]
    if mode != MODES[0]:
        cmd += ["--live", "127.0.0.1:0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    got, client, lines = [0], None, []
    for line in proc.stdout:
        lines.append(line)
        if "live: ws://" in line and mode in MODES[2:]:
            port = int(line.split("ws://127.0.0.1:")[1].split()[0])
            client = reader(port, stall_s if mode == MODES[3] else 0.0, got)
    _, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"{mode}: exit {proc.returncode}: {err[-2000:]}")
    if client is not None:
        client.join(timeout=30)
    summary = json.loads((out / "summary.json").read_text())
    live = next((ln.strip() for ln in lines if ln.strip().startswith("live ")), "")
    pub_mb = publisher_rss_mb(live) or 0.0
    pub_cpu = float(live.split(" MB, CPU ")[1].split()[0]) if " MB, CPU " in live else 0.0
    return {"rtf": summary["real_time_factor"], "rss_mb": int(err.split("peak_rss_kb")[1].split()[0]) / 1024 + pub_mb,
            "cpu_s": float(err.split("cpu_s")[1].split()[0]), "pub_cpu_s": pub_cpu, "read": got[0], "live": live}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--training", type=float, default=40.0, help="training phase (s of robot time)")
    p.add_argument("--stall", type=float, default=10.0, help="how long the stalled client reads nothing (s)")
    p.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    args = p.parse_args()
    check_new(args.out)
    say = Tee()
    load = os.getloadavg()[0]
    say(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"load average {load:.2f} at the start")
    sets = [a for s in (f"phases.training.duration_s={args.training:g}", "phases.test.duration_s=2",
                        "phases.control.duration_s=2") for a in ("--set", s)]
    results = {m: [] for m in MODES}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            for j, mode in enumerate(MODES):
                r = one_run(mode, Path(tmp) / f"{i}-{j}", sets, args.stall)
                results[mode].append(r)
                say(f"run {i + 1}/{args.runs} {mode:<26s} {r['rtf']:.2f}x real time, {r['cpu_s']:.1f} CPU s, "
                    f"peak RSS {r['rss_mb']:.0f} MB, {r['read']} messages read  {r['live']}")
    base = statistics.median(r["rtf"] for r in results[MODES[0]])
    base_rss = statistics.median(r["rss_mb"] for r in results[MODES[0]])
    say(f"\n{args.runs} runs each, interleaved; {args.training:g} + 2 + 2 s of robot time each; load average "
        f"{os.getloadavg()[0]:.2f} at the end")
    base_cpu = statistics.median(r["cpu_s"] for r in results[MODES[0]])
    say(f"{'':26s} {'median x real time':>19s} {'vs without':>11s} {'run CPU s':>10s} {'vs without':>11s} "
        f"{'publisher CPU s':>16s} {'median peak RSS':>16s} {'vs without':>11s}")
    for mode in MODES:
        rtf = statistics.median(r["rtf"] for r in results[mode])
        cpu = statistics.median(r["cpu_s"] for r in results[mode])
        rss = statistics.median(r["rss_mb"] for r in results[mode])
        pub = statistics.median(r["pub_cpu_s"] for r in results[mode])
        say(f"{mode:<26s} {rtf:>19.2f} {100 * (rtf / base - 1):>+10.1f}% {cpu:>10.1f} {100 * (cpu / base_cpu - 1):>+10.1f}% "
            f"{pub:>16.1f} {rss:>13.0f} MB {rss - base_rss:>+8.0f} MB")
    if args.out is not None:
        write_markdown(args.out, "What `snn-rat run --live` costs a run", say.lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
