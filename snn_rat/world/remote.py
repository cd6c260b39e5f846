"""The world in its own process, so that physics and rendering run beside the neurons.

The closed loop's tick at ``t_k`` needs ``obs_k`` and decides ``u_k``; stepping the world
from ``t_k`` to ``t_{k+1}`` with ``u_k`` does not depend on the neural simulation of
``[t_k, t_{k+1})``, and the neural simulation does not depend on ``obs_{k+1}``.  So the
loop starts the step (:meth:`RemoteWorld.start_step`), lets Brian2 simulate the tick,
and collects the observation at the next tick (:meth:`RemoteWorld.result`).  On two
cores this nearly halves the wall time per tick.  Results are identical to stepping in
process: each side is deterministic and they meet only at tick boundaries (tested).

:class:`LocalWorld` has the same interface and steps in the calling process.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import traceback
from pathlib import Path

from .sensors import Pose
from .spec import ArenaSpec, RobotSpec
from .world import Observation, World


class LocalWorld:
    """``start_step``/``result`` over a :class:`World` in this process."""

    def __init__(self, arena: ArenaSpec, robot: RobotSpec, urdf: Path, gui: bool = False):
        self.world = World(arena, robot, urdf=urdf, gui=gui)
        self._pending: Observation | None = None

    def reset(self, seed: int, bumpers: bool | None = None, start: Pose | None = None) -> Observation:
        self._pending = None
        return self.world.reset(seed, bumpers=bumpers, start=start)

    def start_step(self, left: float, right: float) -> None:
        self._pending = self.world.step(left, right)

    def result(self) -> Observation:
        obs, self._pending = self._pending, None
        if obs is None:
            raise RuntimeError("result() without a started step")
        return obs

    def timing(self) -> dict[str, float]:
        return dict(self.world.timing)

    def close(self) -> None:
        self.world.close()


def _serve(conn, arena, robot, urdf, gui) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        world = World(arena, robot, urdf=urdf, gui=gui)
    except BaseException:
        conn.send(("error", traceback.format_exc()))
        return
    conn.send(("ready", None))
    try:
        while True:
            msg = conn.recv()
            op = msg[0]
            try:
                if op == "step":
                    conn.send(("obs", world.step(msg[1], msg[2])))
                elif op == "reset":
                    conn.send(("obs", world.reset(msg[1], bumpers=msg[2], start=msg[3])))
                elif op == "timing":
                    conn.send(("timing", dict(world.timing)))
                elif op == "close":
                    break
            except Exception:
                conn.send(("error", traceback.format_exc()))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        world.close()


class RemoteWorld:
    """A :class:`World` in a child process, driven through a pipe."""

    def __init__(self, arena: ArenaSpec, robot: RobotSpec, urdf: Path, gui: bool = False):
        # fork where available: no re-import of the caller's __main__ (scripts without a
        # main guard, notebooks); the child builds its own pybullet client after the fork
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, arena, robot, Path(urdf), gui), daemon=True)
        self._proc.start()
        child.close()
        self._pending = False
        self._receive("ready")

    def _receive(self, expect: str):
        try:
            kind, payload = self._conn.recv()
        except EOFError:
            raise RuntimeError("the world process ended unexpectedly") from None
        if kind == "error":
            raise RuntimeError(f"the world process failed:\n{payload}")
        if kind != expect:
            raise RuntimeError(f"world process: expected {expect!r}, got {kind!r}")
        return payload

    def reset(self, seed: int, bumpers: bool | None = None, start: Pose | None = None) -> Observation:
        if self._pending:
            self.result()
        self._conn.send(("reset", seed, bumpers, start))
        return self._receive("obs")

    def start_step(self, left: float, right: float) -> None:
        if self._pending:
            raise RuntimeError("start_step() twice without result()")
        self._conn.send(("step", float(left), float(right)))
        self._pending = True

    def result(self) -> Observation:
        if not self._pending:
            raise RuntimeError("result() without a started step")
        self._pending = False
        return self._receive("obs")

    def timing(self) -> dict[str, float]:
        """Wall time the world process spent in each part (benchmarks)."""
        if self._pending:
            raise RuntimeError("timing() while a step is running")
        self._conn.send(("timing",))
        return self._receive("timing")

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            if self._pending:
                self.result()
            self._conn.send(("close",))
        except (OSError, RuntimeError, BrokenPipeError):
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()
        self._conn.close()
        self._proc = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
