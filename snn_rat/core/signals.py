"""One signal policy for a run: SIGINT (Ctrl-C) and SIGTERM (``timeout``, SLURM, a Dask
nanny) ask the run to stop; they do not kill it.

While a :class:`StopRequest` is active (a ``with`` block, in the main thread):

- the first SIGINT or SIGTERM only records the request (:attr:`StopRequest.signum`).  The
  closed loop polls :meth:`StopRequest.__call__` at every tick, ends the current phase at
  the end of the tick under way, and the run saves what it recorded, starts no later
  phase, and is marked ``interrupted``;
- a second SIGINT raises :class:`KeyboardInterrupt` at once (for a loop that hangs); the
  run folder stays loadable, the partial phase unsaved.  A third gets Python's default;
- Brian2's own SIGINT handler (which would end ``Network.run`` early and let the phase
  look complete) is not consulted while the request is active.

Outside the main thread (a Dask or thread-pool worker) no handler can be installed; the
request then only stops on :meth:`StopRequest.set`, which a caller may invoke itself.

Exit codes follow the shell's convention, ``128 + signal number``: 130 for SIGINT, 143 for
SIGTERM (:func:`exit_code`).
"""

from __future__ import annotations

import signal
import threading

HANDLED = (signal.SIGINT, signal.SIGTERM)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_code(signum: int) -> int:
    """The shell's exit code for a process ended by ``signum``: ``128 + signum``."""
    return 128 + int(signum)


class StopRequest:
    """A flag set by the first SIGINT/SIGTERM (or :meth:`set`); call it to poll."""

    def __init__(self):
        self.signum: int | None = None
        self._count = 0
        self._old: dict[int, object] = {}

    def __call__(self) -> bool:
        return self.signum is not None

    def set(self, signum: int = signal.SIGINT) -> None:
        if self.signum is None:
            self.signum = int(signum)

    def _handle(self, signum, frame) -> None:
        self._count += 1
        if self.signum is None:
            self.signum = int(signum)
            return
        if signum == signal.SIGINT:
            # a second Ctrl-C: stop waiting for the tick; restore the default first so
            # that a third one is never swallowed
            signal.signal(signal.SIGINT, signal.default_int_handler)
            raise KeyboardInterrupt

    @property
    def installed(self) -> bool:
        return bool(self._old)

    def __enter__(self) -> "StopRequest":
        if threading.current_thread() is threading.main_thread():
            for s in HANDLED:
                self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)
        self._old = {}
