"""The world in its own process, so that physics and rendering run beside the neurons.

The closed loop's tick at ``t_k`` needs ``obs_k`` and decides ``u_k``; stepping the world
from ``t_k`` to ``t_{k+1}`` with ``u_k`` does not depend on the neural simulation of
``[t_k, t_{k+1})``, and the neural simulation does not depend on ``obs_{k+1}``.  So the
loop starts the step (:meth:`RemoteWorld.start_step`), lets the backend simulate the
tick, and collects the observation at the next tick (:meth:`RemoteWorld.result`).  On two
cores this nearly halves the wall time per tick.  Results are identical to stepping in
process: each side is deterministic and they meet only at tick boundaries (tested).

The child is a fresh interpreter (``python -m snn_rat.worlds.pybullet.remote``) started
with :mod:`subprocess`, not :mod:`multiprocessing`: a daemonic process (a Dask or
``multiprocessing`` pool worker) may not start ``multiprocessing`` children, but it may
start a subprocess.  Parent and child talk over a socket pair wrapped in
:class:`multiprocessing.connection.Connection` (pickled messages).

The world process never outlives its run.  It ignores SIGINT and SIGTERM (a Ctrl-C in a
terminal, or a scheduler's SIGTERM to the job's process group, reaches the child too; the
parent decides, :mod:`snn_rat.core.signals`, and closes the world), and it exits

- when the parent's end of the socket closes (the parent ended, however it ended), and
- when its parent process is gone, checked every :data:`WATCHDOG_S` seconds by a watchdog
  thread, in case another process inherited the parent's end of the socket (a fork).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection
from pathlib import Path

from ..observation import Observation, StepInfo
from ..spec import ArenaSpec, RobotSpec

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[3])  # the folder holding snn_rat/
WATCHDOG_S = 0.25


class WorldProcessError(RuntimeError):
    """The world process failed or ended; the message carries its traceback."""


def _watch_parent(parent_pid: int) -> None:
    """End this process as soon as ``parent_pid`` is no longer its parent."""
    while os.getppid() == parent_pid:
        time.sleep(WATCHDOG_S)
    os._exit(0)


def _serve(conn: Connection, parent_pid: int | None = None) -> None:
    from .world import World

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent handles both and closes us
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if parent_pid is not None:
        if os.getppid() != parent_pid:
            return  # the parent died before we got here
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="watchdog").start()
    try:
        arena, robot, urdf, gui = conn.recv()
        world = World(arena, robot, urdf=urdf, gui=gui)
    except BaseException:
        conn.send(("error", traceback.format_exc()))
        return
    conn.send(("ready", world.sensor_periods))
    try:
        while True:
            msg = conn.recv()
            op = msg[0]
            try:
                if op == "step":
                    conn.send(("obs", world.step(msg[1], msg[2])))
                elif op == "reset":
                    conn.send(("obs", world.reset(msg[1], msg[2])))
                elif op == "timing":
                    conn.send(("timing", world.timing()))
                elif op == "close":
                    break
            except Exception:
                conn.send(("error", traceback.format_exc()))
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        world.close()


class RemoteWorld:
    """A pybullet :class:`~snn_rat.worlds.pybullet.world.World` in a child process."""

    def __init__(self, arena: ArenaSpec, robot: RobotSpec, urdf: Path, gui: bool = False):
        self.arena, self.robot_spec = arena, robot
        parent, child = socket.socketpair()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (_PACKAGE_ROOT, env.get("PYTHONPATH", "")) if p)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "snn_rat.worlds.pybullet.remote", str(child.fileno()), str(os.getpid())],
                pass_fds=(child.fileno(),), env=env, stdin=subprocess.DEVNULL)
        finally:
            child.close()
        self._conn = Connection(parent.detach())
        self._pending = False
        self._conn.send((arena, robot, Path(urdf), gui))
        self.sensor_periods = self._receive("ready")

    @property
    def control_period_s(self) -> float:
        return self.robot_spec.physics.control_period_s

    @property
    def pid(self) -> int | None:
        """The world process's pid (``None`` once closed)."""
        return self._proc.pid if self._proc is not None else None

    def _receive(self, expect: str):
        try:
            kind, payload = self._conn.recv()
        except (EOFError, OSError):
            raise self._ended() from None
        if kind == "error":
            raise WorldProcessError(f"the world process failed:\n{payload}")
        if kind != expect:
            raise WorldProcessError(f"world process: expected {expect!r}, got {kind!r}")
        return payload

    def _send(self, msg: tuple) -> None:
        try:
            self._conn.send(msg)
        except OSError:
            raise self._ended() from None

    def _ended(self) -> WorldProcessError:
        """The error for a world process that is gone, saying how it ended."""
        how = ""
        try:
            code = self._proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            code = None
        if code is not None and code < 0:
            try:
                how = f" (killed by {signal.Signals(-code).name})"
            except ValueError:
                how = f" (killed by signal {-code})"
        elif code is not None:
            how = f" (exit code {code})"
        return WorldProcessError(f"the world process (pid {self._proc.pid}) ended unexpectedly{how}")

    def reset(self, seed: int, options: dict | None = None) -> tuple[Observation, StepInfo]:
        if self._pending:
            self.result()
        self._send(("reset", seed, dict(options or {})))
        return self._receive("obs")

    def start_step(self, left: float, right: float) -> None:
        if self._pending:
            raise RuntimeError("start_step() twice without result()")
        self._send(("step", float(left), float(right)))
        self._pending = True

    def result(self) -> tuple[Observation, StepInfo]:
        if not self._pending:
            raise RuntimeError("result() without a started step")
        self._pending = False
        return self._receive("obs")

    def timing(self) -> dict[str, float]:
        """Wall time the world process spent in each part (benchmarks)."""
        if self._pending:
            raise RuntimeError("timing() while a step is running")
        self._send(("timing",))
        return self._receive("timing")

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            if self._pending:
                self.result()
            self._conn.send(("close",))
        except (OSError, RuntimeError):
            pass
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._conn.close()
        self._proc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[1])), int(sys.argv[2]) if len(sys.argv) > 2 else None)
