"""Progress of a run on stderr: a tqdm bar per phase on a terminal, a plain line at every
10 % of a phase otherwise (a log file then holds about ten lines a phase, not hundreds of
carriage-return frames).

Both show the phase, robot time done and due (s), the real-time factor (robot seconds per
wall-clock second since the phase started) and the wall-clock time left at that factor.
"""

from __future__ import annotations

import sys

STEPS = 10  # plain lines per phase: one at every 10 %


def _clock(s: float) -> str:
    """Wall-clock seconds as ``M:SS`` (``H:MM:SS`` from an hour)."""
    s = max(0, int(round(s)))
    h, m = divmod(s, 3600)
    m, sec = divmod(m, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class Progress:
    """A ``progress(phase, t_s, duration_s, wall_s)`` callback for
    :func:`snn_rat.experiment.run_experiment`: ``t_s`` robot seconds of ``duration_s`` done
    after ``wall_s`` wall-clock seconds.  ``tty`` (default: whether ``stream`` is a
    terminal) picks the tqdm bar or the plain lines.  Call :meth:`close` at the end."""

    def __init__(self, stream=None, tty: bool | None = None):
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty()) if isatty is not None else False
        self.tty = tty
        self.phase: str | None = None
        self.bar = None
        self.step = -1  # the last 10 % step printed (plain lines)

    def __call__(self, phase: str, t_s: float, duration_s: float, wall_s: float) -> None:
        if phase != self.phase:
            self._end_phase()
            self.phase, self.step = phase, 0
            if self.tty:
                from tqdm import tqdm

                self.bar = tqdm(total=duration_s, desc=f"  {phase:<10s}", file=self.stream, leave=True,
                                bar_format="{desc} {percentage:3.0f}%|{bar:24}| {postfix}", dynamic_ncols=True)
        rtf = t_s / wall_s if wall_s > 0 else float("inf")
        left = (duration_s - t_s) / rtf if rtf > 0 else float("inf")
        text = f"{t_s:.0f}/{duration_s:.0f} s robot, {rtf:.1f}x real time, {_clock(left)} left"
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.update(min(t_s, duration_s) - self.bar.n)
        else:
            step = int(STEPS * t_s / duration_s + 1e-9) if duration_s > 0 else STEPS
            if step > self.step:
                self.step = step
                pct = 100 * min(1.0, t_s / duration_s) if duration_s > 0 else 100.0
                self.stream.write(f"  {phase:<10s} {pct:3.0f}%  {text}\n")
                self.stream.flush()
        if duration_s > 0 and t_s >= duration_s:
            self._end_phase()

    def _end_phase(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self.phase = None

    def close(self) -> None:
        """End the bar of a phase under way (a run stopped or failed)."""
        self._end_phase()
