"""The circuit drawn from its file: every neuron and every synapse of a circuit
(``circuits/*.toml``), with the sensor channel that drives each input neuron and the
actuator each motor neuron drives, read from a bindings file.

Layout: a neuron's column is the length of the longest synaptic path that reaches it from
a neuron nothing drives (``column(n) = 1 + max column(pre)``, 0 for a source); neurons bound
to an actuator all go to the last column, so the motor neurons read as the circuit's
output. Within a column neurons are grouped by population, in the circuit file's order.
Static synapses are grey, their width growing with the weight; plastic ones are red, drawn
with their rule and learning rate, and labelled with the initial weight; an error rule's
teacher (its third factor, not a synapse) is a dashed purple arrow onto the post neuron. Run::

    python -m snn_rat.plots.circuit associative_turns --bindings associative_turns -o FILE.png
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

from ..model.circuit import CircuitSpec, load_circuit  # noqa: E402
from .common import save_figure  # noqa: E402


@dataclass(frozen=True)
class Layout:
    """Where each neuron sits (column, row; rows from the top) and what labels it."""

    position: dict[str, tuple[float, float]]
    sensor: dict[str, str]
    actuator: dict[str, str]


def columns(spec: CircuitSpec, motors: set[str]) -> dict[str, int]:
    """Column of each neuron: the longest synaptic path from a source, motors last.

    A cycle (recurrent synapses) is cut at the edge that closes it: such a path counts once.
    """
    pres: dict[str, list[str]] = {n: [] for n in spec.names}
    for s in spec.synapses:
        pres[s.post].append(s.pre)
    col: dict[str, int] = {}

    def depth(name: str, visiting: frozenset) -> int:
        if name in col:
            return col[name]
        ahead = [depth(p, visiting | {name}) for p in pres[name] if p not in visiting and p != name]
        col[name] = 1 + max(ahead) if ahead else 0
        return col[name]

    for n in spec.names:
        depth(n, frozenset())
    if motors:
        last = max(max(col.values()), 1 + max((c for n, c in col.items() if n not in motors), default=0))
        for m in motors:
            col[m] = last
    return col


def layout(spec: CircuitSpec, bindings=None) -> Layout:
    """Positions of every neuron of ``spec``; sensor and actuator labels from ``bindings``."""
    sensor, actuator = {}, {}
    if bindings is not None:
        for name, b in bindings.inputs.items():
            what = b.channel + (f" {b.color}" if b.color else "") + (
                f" ({b.field} half)" if getattr(b, "field", "frame") != "frame" else "")
            sensor[name] = what
        actuator = {name: o.actuator for name, o in bindings.outputs.items()}
    motors = set(actuator) or {n.name for n in spec.neurons if n.group == "motor"}
    col = columns(spec, motors)
    by_col: dict[int, list[str]] = {}
    order = {n.name: i for i, n in enumerate(spec.neurons)}
    group = {n.name: n.group for n in spec.neurons}
    first_of_group = {}
    for n in spec.neurons:
        first_of_group.setdefault(n.group, order[n.name])
    for name in sorted(spec.names, key=lambda n: (first_of_group[group[n]], order[n])):
        by_col.setdefault(col[name], []).append(name)
    tallest = max(len(v) for v in by_col.values())
    position = {}
    for c, names in by_col.items():  # a short column spread out, up to 2.5 rows apart, centred
        gap = min(2.5, (tallest - 1) / max(len(names) - 1, 1)) if len(names) > 1 else 1.0
        offset = (tallest - 1 - gap * (len(names) - 1)) / 2.0
        for r, name in enumerate(names):
            position[name] = (float(c), offset + gap * r)
    return Layout(position, sensor, actuator)


def draw_circuit(spec: CircuitSpec, bindings=None):
    """The figure of ``spec``: neurons as circles, synapses as arrows (see the module text)."""
    lay = layout(spec, bindings)
    ncol = 1 + int(max(x for x, _ in lay.position.values()))
    nrow = 1 + int(max(y for _, y in lay.position.values()))
    fig, ax = plt.subplots(figsize=(2.4 + 2.6 * ncol, 1.2 + 0.42 * nrow))
    plastic = {(p.pre, p.post): p for p in spec.plastic}
    for s in spec.synapses:
        (x0, y0), (x1, y1) = lay.position[s.pre], lay.position[s.post]
        rule = plastic.get((s.pre, s.post))
        colour = "#c0392b" if rule else "#7f8c8d"
        width = 2.2 if rule else 0.5 + 1.2 * min(abs(s.weight), 1.5) / 1.5
        bend = 0.0 if x1 > x0 else 0.35
        ax.add_patch(FancyArrowPatch((x0, y0), (x1, y1), arrowstyle="-|>", mutation_scale=9,
                                     color=colour, lw=width, shrinkA=9, shrinkB=9, alpha=0.85,
                                     connectionstyle=f"arc3,rad={bend}", zorder=1))
        if rule:
            ax.text(0.9 * x0 + 0.1 * x1, 0.9 * y0 + 0.1 * y1 - 0.12,
                    f"{rule.rule}, eta {rule.eta:g}, w0 {s.weight:g}", fontsize=6.5,
                    color=colour, ha="left", va="bottom", zorder=3)
    for pair in sorted({(p.teacher, p.post) for p in spec.plastic if p.teacher}):
        (x0, y0), (x1, y1) = lay.position[pair[0]], lay.position[pair[1]]
        ax.add_patch(FancyArrowPatch((x0, y0), (x1, y1), arrowstyle="-|>", mutation_scale=9, color="#8e44ad",
                                     lw=1.2, ls="--", shrinkA=9, shrinkB=9, connectionstyle="arc3,rad=-0.15",
                                     zorder=1))
        ax.text(0.55 * x0 + 0.45 * x1, 0.55 * y0 + 0.45 * y1 + 0.3, "teacher (third factor)", fontsize=6.5,
                color="#8e44ad", ha="center", zorder=3)
    groups = sorted({n.group for n in spec.neurons})
    palette = plt.get_cmap("tab10")
    tint = {g: palette(i % 10) for i, g in enumerate(groups)}
    for n in spec.neurons:
        x, y = lay.position[n.name]
        ax.scatter([x], [y], s=230, color=tint[n.group], edgecolor="black", lw=0.6, zorder=2)
        ax.text(x, y - 0.32, n.name, fontsize=7, ha="center", va="bottom", zorder=3)
        if n.name in lay.sensor:
            ax.text(x - 0.12, y, lay.sensor[n.name] + " \u2192", fontsize=6.5, ha="right", va="center",
                    color="#1f4e79")
        if n.name in lay.actuator:
            ax.text(x + 0.12, y, "\u2192 " + lay.actuator[n.name], fontsize=7, ha="left", va="center",
                    color="#1f4e79", weight="bold")
    n_syn, n_pl = len(spec.synapses), len(spec.plastic)
    ax.set_title(f"{spec.name}: {len(spec.neurons)} neurons, {n_syn} synapses ({n_pl} plastic, red)",
                 fontsize=9)
    ax.set_xlim(-0.9, ncol - 0.45)
    ax.set_ylim(nrow - 0.4, -0.8)
    ax.axis("off")
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    """``python -m snn_rat.plots.circuit CIRCUIT [--bindings B] -o FILE.png [--force]``."""
    p = argparse.ArgumentParser(prog="python -m snn_rat.plots.circuit", description=__doc__.splitlines()[0])
    p.add_argument("circuit", help="circuit file, or a name in circuits/")
    p.add_argument("--bindings", help="bindings file, or a name in experiments/bindings/ (labels the sensors "
                                      "and actuators)")
    p.add_argument("-o", "--out", required=True, help="PNG file to write")
    p.add_argument("--force", action="store_true", help="replace the file if it exists")
    args = p.parse_args(argv)
    from ..core.config import ConfigError
    from ..interface.bindings import load_bindings

    out = Path(args.out)
    if out.exists() and not args.force:
        print(f"{p.prog}: error: {out} exists (--force to replace it)", file=sys.stderr)
        return 2
    try:
        spec = load_circuit(args.circuit)
        bindings = load_bindings(args.bindings) if args.bindings else None
    except (ConfigError, OSError, ValueError) as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    save_figure(draw_circuit(spec, bindings), out, dpi=130)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
