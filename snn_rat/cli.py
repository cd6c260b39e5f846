"""Command line: ``snn-rat run | seeds | export | world | plot``.

Arguments, output folders and progress only; the work is done by library functions.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def cmd_world(args) -> int:
    from . import record
    from .config import to_dict
    from .experiment import default_out
    from .plots import save_world_figures
    from .world.demo import DemoScript, demo_summary, run_world_demo
    from .world.spec import load_arena, load_robot
    from .world.world import World

    overrides = tuple(args.set or ())
    arena = load_arena(args.arena, overrides)
    robot, urdf = load_robot(args.robot, overrides)
    out = Path(args.out) if args.out else default_out("world")
    script = DemoScript()
    config = {"arena": to_dict(arena), "robot": to_dict(robot), "urdf": str(urdf),
              "script": to_dict(script), "seed": args.seed, "overrides": list(overrides)}
    run_dir = record.create_run_dir(out, "world_demo", args.seed, config)
    print(f"snn-rat world: arena {arena.name}, seed {args.seed} -> {run_dir}")
    wall0 = time.perf_counter()
    try:
        with World(arena, robot, urdf=urdf, gui=args.gui) as world:
            data = run_world_demo(world, args.seed, script)
    except KeyboardInterrupt:
        record.mark(run_dir, "interrupted")
        print("interrupted; the run folder is marked incomplete", file=sys.stderr)
        return 130
    wall = time.perf_counter() - wall0
    summary = demo_summary(data)
    summary["real_time_factor"] = summary["duration_s"] / wall
    record.write_arrays(run_dir / "world.npz", data)
    record.write_json(run_dir / "summary.json", summary)
    record.mark(run_dir, "complete")
    figures = save_world_figures(record.load_run(run_dir))
    print(f"  drove {summary['distance_m']:.2f} m in {summary['duration_s']:.1f} s of robot time "
          f"({summary['real_time_factor']:.1f}x real time)")
    print(f"  bumper crossings: peak vibration {', '.join(f'{p:.1f}' for p in summary['bumper_span_peaks_m_s2'])} m/s^2; "
          f"flat driving max {summary['flat_driving_max_vibration_m_s2']:.2f} m/s^2")
    print(f"  odometry error {100 * summary['odometry_error_m']:.1f} cm "
          f"({100 * summary['odometry_error_fraction']:.1f}% of the distance)")
    for f in figures:
        print(f"  figure {f}")
    return 0


def cmd_plot(args) -> int:
    from . import record
    from .plots import save_figures

    run = record.load_run(args.run)
    try:
        paths = save_figures(run)
    except ValueError as exc:
        print(f"snn-rat plot: {exc}", file=sys.stderr)
        return 2
    for f in paths:
        print(f"figure {f}")
    return 0


def cmd_export_nir(args) -> int:
    from . import record
    from .circuit.nir import decode_metadata, run_snapshot, to_nir, write
    from .circuit.spec import load_circuit

    if args.run:
        spec, weights, source = run_snapshot(record.load_run(args.run), args.at)
    else:
        spec = load_circuit(args.circuit, tuple(args.set or ()))
        weights, source = None, {"circuit": args.circuit}
    out = Path(args.output)
    if out.exists() and not args.force:
        print(f"snn-rat export: {out} exists; use --force to replace it", file=sys.stderr)
        return 2
    graph = to_nir(spec, weights, inputs=args.inputs, weight_bits=args.weight_bits, source=source)
    write(out, graph)
    meta = decode_metadata(graph.metadata)
    plastic = meta.get("plasticity", {}).get("node")
    print(f"wrote {out}: {len(graph.nodes)} nodes, {len(graph.edges)} edges, dt {meta['dt_s'] * 1e3:g} ms"
          + (f", {args.weight_bits}-bit weights" if args.weight_bits else ""))
    if plastic:
        w = float(graph.nodes[plastic].weight.ravel()[0])
        print(f"  {plastic}: W = {w:.6g} s (jump {w / float(graph.nodes['motion'].tau[0]):.4f})  [{source.get('at', 'file')}]")
    return 0


def _summary_lines(run) -> list[str]:
    s = run.summary
    if run.kind != "associative_learning":
        return []
    out = []
    if s.get("weight_start") is not None:
        out.append(f"colour -> motion weight: {s['weight_start']:.3f} at the start of training, "
                   f"{s['weight_end']:.3f} at its end")
    for name, p in s.get("phases", {}).items():
        a = p["avoidances"]
        out.append(f"{name}: {a['vibration']} avoidances by vibration, {a['color']} by colour; "
                   f"{p['red_zone_entries']} red-zone entries, {p['bumper_contacts']} bumper contacts")
    if s.get("real_time_factor"):
        out.append(f"{s['real_time_factor']:.1f}x real time")
    return out


def cmd_seeds(args) -> int:
    from .experiment import load_experiment, run_seeds

    overrides = tuple(args.set or ())
    load_experiment(args.experiment, overrides)  # fail before creating a folder
    seeds = _parse_seeds(args.seeds)
    try:
        res = run_seeds(args.experiment, seeds, args.out, overrides,
                        progress=None if args.quiet else ProgressBar())
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    print(f"seeds {seeds} -> {args.out}/seeds.json")
    for seed, s in res["summaries"].items():
        ph = s.get("phases", {})
        if "training" in ph:
            t = ph["training"]
            line = (f"  seed {seed}: weight {t['weight_start']:.2f} -> {t['weight_end']:.2f}; contacts/min "
                    f"{t['bumper_contacts_per_min_first_third']:.1f} -> {t['bumper_contacts_per_min_last_third']:.1f}")
            for name in ("test", "control"):
                if name in ph:
                    line += (f"; {name}: {ph[name]['avoidances']['color']} colour avoidances, "
                             f"{ph[name]['red_zone_entries']} red-zone entries")
            print(line)
    for k, v in res.get("median", {}).items():
        print(f"  median {k}: {v:g}")
    return 0


def _parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        elif part.strip():
            out.append(int(part))
    if not out or any(s < 0 for s in out):
        raise SystemExit(f"snn-rat seeds: bad --seeds {text!r} (e.g. 0-4 or 0,2,5)")
    return out


class ProgressBar:
    """One line on stderr: phase, simulated time, real-time factor."""

    def __init__(self, width: int = 30, stream=None):
        self.width = width
        self.stream = stream or sys.stderr
        self.phase = None

    def __call__(self, phase: str, t_s: float, duration_s: float, wall_s: float) -> None:
        if phase != self.phase and self.phase is not None:
            self.stream.write("\n")
        self.phase = phase
        f = min(1.0, t_s / duration_s) if duration_s > 0 else 1.0
        bar = "#" * int(round(f * self.width))
        rtf = t_s / wall_s if wall_s > 0 else float("inf")
        self.stream.write(f"\r  {phase:<10s} [{bar:<{self.width}s}] {t_s:6.1f}/{duration_s:.0f} s  "
                          f"{rtf:5.1f}x real time")
        if f >= 1.0:
            self.stream.write("\n")
            self.phase = None
        self.stream.flush()


def cmd_run(args) -> int:
    from .experiment import load_experiment, run_experiment

    overrides = tuple(args.set or ())
    cfg, path, _ = load_experiment(args.experiment, overrides)  # fail before creating a folder
    print(f"snn-rat run: {path} (seed {cfg.seed if args.seed is None else args.seed})")
    try:
        run = run_experiment(args.experiment, out=args.out, seed=args.seed, overrides=overrides,
                             progress=None if args.quiet else ProgressBar())
    except KeyboardInterrupt:
        print("\ninterrupted: the run folder is kept, marked incomplete", file=sys.stderr)
        return 130
    print(f"  run folder {run.path}")
    for line in _summary_lines(run):
        print(f"  {line}")
    for f in sorted((run.path / "figures").glob("*.png")):
        print(f"  figure {f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="snn-rat", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    from .experiment import DEFAULT_EXPERIMENT

    r = sub.add_parser("run", help="run an experiment file into a run folder, with its figures")
    r.add_argument("experiment", nargs="?", default=DEFAULT_EXPERIMENT,
                   help=f"experiment file, or a name in experiments/ (default: {DEFAULT_EXPERIMENT})")
    r.add_argument("--out", help="run folder to create (default: runs/NAME-DATE-TIME)")
    r.add_argument("--seed", type=int, help="replaces the experiment file's seed")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a key of the experiment file, e.g. walk.duration_s=60 (repeatable)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    sd = sub.add_parser("seeds", help="run an experiment for several seeds and summarise them")
    sd.add_argument("experiment", nargs="?", default=DEFAULT_EXPERIMENT)
    sd.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,2,5 (default 0-4)")
    sd.add_argument("--out", required=True, help="folder for seed-N run folders and seeds.json")
    sd.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key (repeatable)")
    sd.add_argument("--quiet", action="store_true", help="no progress bar")
    sd.set_defaults(func=cmd_seeds)

    ex = sub.add_parser("export", help="export the circuit to a neuromorphic exchange format")
    exs = ex.add_subparsers(dest="format", required=True)
    en = exs.add_parser("nir", help="the circuit as a NIR graph (nir.read can load it)")
    en.add_argument("circuit", nargs="?", default="associative", help="circuit file or name in circuits/")
    en.add_argument("--run", help="take the circuit and its learned weights from this run folder")
    en.add_argument("--at", default="end", help="with --run: start, end or a time in seconds (default end)")
    en.add_argument("--weight-bits", type=int, help="quantise weights to N-bit mantissas with a shared exponent")
    en.add_argument("--inputs", choices=("spikes", "drives"), default="spikes",
                    help="sensor neurons as spike inputs (default) or as LIF nodes fed by their drives")
    en.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a circuit key")
    en.add_argument("-o", "--output", required=True, help="the .nir file to write")
    en.add_argument("--force", action="store_true", help="replace an existing file")
    en.set_defaults(func=cmd_export_nir)

    w = sub.add_parser("world", help="drive a scripted path through an arena and plot every sensor")
    w.add_argument("arena", nargs="?", default="open_field",
                   help="arena file, or a name in sim/arenas (default: open_field)")
    w.add_argument("--robot", default="rat_bot", help="robot file, or a name in sim/robots")
    w.add_argument("--out", help="run folder to create (default: runs/world-DATE-TIME)")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, e.g. arena.bumpers[0].height_m=0.02 (repeatable)")
    w.add_argument("--gui", action="store_true", help="open pybullet's window (needs a display)")
    w.set_defaults(func=cmd_world)

    pl = sub.add_parser("plot", help="redraw the figures of a saved run")
    pl.add_argument("run", help="run folder")
    pl.set_defaults(func=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    from .config import ConfigError
    from .record import RunError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, RunError, ValueError) as exc:
        print(f"snn-rat: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
