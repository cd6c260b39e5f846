"""How long an extinction phase must be for a fade: the fade (avoidances in the last third
of the phase over the first third) that an extinction phase of each length would give,
read from runs whose extinction phase was the longest of them.

Run: ``python benchmarks/extinction_length.py RUN [RUN ...] [--phase extinction]
[--lengths 240,480,720,960] [--out FILE.md]``.

A phase of length ``T`` is the first ``T`` s of a longer one: nothing in a phase depends on
its length until it ends (it starts from the same pose and weights and draws from the same
streams), so the avoidance onsets of ``events.json`` in ``[0, T/3)`` and ``[2T/3, T)``
give that phase's first and last third.  For each run and length: the two counts (all
avoidances, as the battery's extinction row counts them), the fade ``last / first``, and
the cue's weight onto ``avoid`` at the phase's end (of the longest phase only).  Prints
the shortest length whose fade is at most 1/2 in every run given.  Used to choose the
extinction phase's length on seeds outside the battery's (``docs/CONDITIONING.md``); a
measurement, not a test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from report import Tee, check_new, run_name, sweeps_of, write_markdown  # noqa: E402


def fades(run, phase: str, lengths: list[float]) -> list[tuple[float, int, int, float]]:
    """``(T, first third, last third, last / first)`` for each length ``T`` (s)."""
    if phase not in run.summary.get("phases", {}):
        raise SystemExit(f"{run.path}: no phase {phase!r} in its summary.json (an unfinished run?)")
    dur = float(run.summary["phases"][phase]["duration_s"])
    if max(lengths) > dur + 1e-9:
        raise SystemExit(f"{run.path}: phase {phase!r} lasts {dur:g} s, shorter than {max(lengths):g} s")
    t = [float(e["t"]) for e in run.events if e["phase"] == phase]
    out = []
    for T in lengths:
        first = sum(1 for x in t if x < T / 3)
        last = sum(1 for x in t if 2 * T / 3 <= x < T)
        out.append((T, first, last, last / first if first else float("nan")))
    return out


def main(argv=None) -> int:
    from snn_rat.results.store import load_run

    ap = argparse.ArgumentParser(prog="python benchmarks/extinction_length.py", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--phase", default="extinction")
    ap.add_argument("--lengths", default="240,480,720,960")
    ap.add_argument("--out", type=Path, help="also write what is printed to this Markdown file (must not exist)")
    ap.add_argument("--title", default="How long an extinction phase must be for a fade",
                    help="the Markdown file's title")
    args = ap.parse_args(argv)
    check_new(args.out)
    lengths = [float(x) for x in args.lengths.split(",")]
    say = Tee()
    for line in sweeps_of(args.runs):
        say(line)
    say(f"phase {args.phase!r}: avoidances (all causes) in the first and last third of its first T s")
    say(f"{'run':<28s} {'rule':<6s} {'red->avoid at end':>18s}  " + "  ".join(f"{'T=' + format(T, 'g'):>16s}"
                                                                         for T in lengths))
    ok = {T: True for T in lengths}
    for path in args.runs:
        run = load_run(path)
        rule = {p.get("rule", "oja") for p in run.config["circuit"].get("plastic", [])}
        rows = fades(run, args.phase, lengths)
        red = run.summary["phases"][args.phase]["plastic_weights_end"].get("color_red->avoid", float("nan"))
        cells = []
        for T, first, last, fade in rows:
            cells.append(f"{first:>3d}/{last:<3d} {fade:>6.2f}  ")
            ok[T] = ok[T] and fade <= 0.5
        say(f"{run_name(path):<28s} {'/'.join(sorted(rule)):<6s} {red:>18.3f}  " + "".join(f"{c:>18s}" for c in cells))
    good = [T for T in lengths if ok[T]]
    say("\nfade (last / first) <= 1/2 in every run: " + (", ".join(f"T = {T:g} s" for T in good) or "at no length")
        + (f"; the shortest: {min(good):g} s" if good else ""))
    if args.out is not None:
        write_markdown(args.out, args.title, say.lines, speed=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
