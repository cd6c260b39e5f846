"""Which way a closed-loop run's colour avoidances turn (:mod:`snn_rat.analysis.turns`), read
from a saved run: ``python -m snn_rat.tasks.closed_loop.turns RUN [RUN ...] [--phase test]``."""

from __future__ import annotations

import argparse

from ...analysis.turns import turn_measures
from ...control.behaviour import MODES


def run_measures(run, phase: str = "test") -> dict:
    """:func:`turn_measures` of one phase of a saved run."""
    from ...core.config import build
    from ...worlds.arena import ArenaSpec

    arena = build(ArenaSpec, run.config["arena"], str(run.path / "config.json"), "arena")
    d = run.phase(phase)
    ticks = {k: d.stream(k) for k in ("t", "x", "y", "yaw", "mode", "left", "right")}
    return turn_measures(ticks, [e for e in run.events if e["phase"] == phase], arena, MODES.index("turn"))


def main(argv=None) -> int:
    from ...results.store import load_run

    ap = argparse.ArgumentParser(prog="python -m snn_rat.tasks.closed_loop.turns", description="Which way a run's colour avoidances turn")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phase", default="test")
    args = ap.parse_args(argv)
    for path in args.runs:
        m = run_measures(load_run(path), args.phase)
        print(f"{path}: {m['color_avoidances']} colour avoidances, {m['left_red_behind']} leave red behind; "
              f"{m['off_axis']} off-axis onsets, {m['turned_away']} turn away from red's side")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
