"""Run the ``snn-rat`` command line with real signals sent at a chosen closed-loop tick.

    python tests/faults/inject.py PHASE TICK SIGNALS -- snn-rat arguments...

When tick ``TICK - 1`` of phase ``PHASE`` has run (``TICK`` ticks recorded), the process
sends itself each signal of the comma-separated ``SIGNALS`` (``SIGINT``, ``SIGTERM``) with
``os.kill``: the kernel delivers them to the handlers the run installed, as it delivers a
Ctrl-C from a terminal.  A run that honours the stop ends the phase with ``TICK`` ticks.
"""

import os
import signal
import sys

from snn_rat.cli import main
from snn_rat.loop import closed_loop


def install(phase: str, tick: int, signals: list[str]) -> None:
    run_tick = closed_loop.ClosedLoop._tick

    def tick_then_signal(self, t_s):
        run_tick(self, t_s)
        ps = self._phase
        if ps is not None and ps.name == phase and ps.k == tick and not ps.stopped:
            for name in signals:
                os.kill(os.getpid(), getattr(signal, name))

    closed_loop.ClosedLoop._tick = tick_then_signal


if __name__ == "__main__":
    phase, tick, sigs, sep, *argv = sys.argv[1:]
    assert sep == "--", "usage: inject.py PHASE TICK SIGNALS -- ARGS..."
    install(phase, int(tick), sigs.split(","))
    sys.exit(main(argv))
