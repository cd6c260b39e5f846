"""The conditioning battery's table: each classic phenomenon, the rat result, and what
each learning rule makes of it over the seeds of its sweeps:
``python -m snn_rat.tasks.closed_loop.conditioning SWEEP_DIR... [--out FILE.md [--force]]``.

A sweep folder holds runs of one design (``experiments/conditioning_*.toml``), usually
over both circuits (``--vary circuit=conditioning,conditioning_error``); the rule of a
run is read from its resolved circuit, the design from its experiment's name, and an
acquisition trained with the robot acting on the conditioned neuron (``unbind = []``) is
the design's instrumental variant.  Per phenomenon a per-seed measure of the design and of
its own control, both in avoidance onsets per minute of the phase's scored time:

- the tests of one cue (acquisition, blocking, overshadowing, latent inhibition,
  second-order) count the avoidances the analysis attributes to colour input (so that
  place-driven avoidances near the bump area, a context's own association, do not count
  for the cue);
- extinction, spontaneous recovery and renewal count every avoidance (the cue's and the
  context's: renewal in Rescorla-Wagner's account comes from the context A's own strength).
  Extinction compares the last third of the extinction phase with the last third of its
  control, the same phase from the same weights and start with plasticity off (so a drift
  within the phase, such as the first avoidances of a start facing the cue, is not read as
  extinction); the fade within the phase, last third over first third seed by seed, is in
  :func:`extinction_rows`.

The effect is the paired difference (design minus control, seed by seed): its median, the
bootstrap 95% interval of the median and the Wilcoxon signed-rank p
(:func:`snn_rat.analysis.stats.paired`); **shown** when the interval excludes 0 on the
side the rat result predicts and p < 0.05, **opposite** when it excludes 0 on the other
side and p < 0.05, **not shown** otherwise.  The same designs are read again in the
weights (:func:`weight_table`): the design's cue weight onto ``avoid`` at the two phases,
the same statistics and verdicts, so that what a rule learned shows where a behaviour at
its floor or ceiling cannot.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...results.conditioning import RULES, collect, per_minute, rule_of
from .metrics import rows_until_first_bump

SEEDS = 10   # the battery's seeds, 0-9: a cell over fewer says it is partial


@dataclass(frozen=True)
class Phenomenon:
    """One row of the table: the design (experiment name and variant), the phases whose
    measure is compared (``design`` vs ``control``; ``"PHASE:first"`` / ``":last"`` for a
    third of a phase), which avoidances count (``"color"`` or ``"all"``), the sign the rat
    result predicts for design minus control (+1 or -1), and the rat result."""

    name: str
    experiment: str
    design: str
    control: str
    count: str
    sign: int
    rat: str
    instrumental: bool = False

    @property
    def cue(self) -> str:
        """The cue whose association the design is about: blue where the design's phase
        tests blue, else red."""
        return "color_blue" if "blue" in self.design else "color_red"


PHENOMENA = (
    Phenomenon("acquisition (Pavlovian)", "conditioning_acquisition", "test", "control", "color", +1,
               "Rats come to fear a cue paired with shock: conditioned suppression of lever pressing grows over "
               "pairings (Estes & Skinner 1941, rats; Pavlov 1927, dogs)"),
    Phenomenon("acquisition (instrumental: acting on what it learns)", "conditioning_acquisition", "test", "control",
               "color", +1, "Avoidance learned while acting on it is sustained by the avoidance itself (two-factor "
               "theory: Mowrer 1947; rats, shuttle box)", instrumental=True),
    Phenomenon("extinction", "conditioning_extinction", "extinction:last", "extinction_control:last", "all", -1,
               "The cue without the shock: the conditioned response fades over trials (Pavlov 1927; in rats, "
               "Bouton 2004, Learn Mem 11:485, a review)"),
    Phenomenon("spontaneous recovery", "conditioning_extinction", "test_after_pause", "test_extinguished", "all", +1,
               "After extinction and a pause the response partly returns (Pavlov 1927; in rats, Rescorla 2004, "
               "Learn Mem 11:501, a review)"),
    Phenomenon("renewal (ABA)", "conditioning_extinction", "test_renewal", "test_extinguished", "all", +1,
               "Extinguished in context B, the fear returns when tested back in the acquisition context A "
               "(Bouton & Bolles 1979, Learn Motiv 10:445; rats, conditioned suppression)"),
    Phenomenon("blocking", "conditioning_blocking", "test_blue", "test_blue_control", "color", -1,
               "A cue added to one already trained gains little: the added light suppresses far less than after "
               "compound training alone (Kamin 1969; rats, conditioned suppression)"),
    Phenomenon("overshadowing", "conditioning_overshadowing", "test_blue", "test_blue_alone", "color", -1,
               "The weaker element of a compound gains less than when trained alone (Pavlov 1927; in rats, "
               "Mackintosh 1976, Anim Learn Behav 4:186)"),
    Phenomenon("latent inhibition", "conditioning_latent_inhibition", "test", "test_control", "color", -1,
               "A cue shown often without consequence is conditioned more slowly (Lubow & Moore 1959, sheep and "
               "goats; in rats, Lubow 1973, Psychol Bull 79:398, a review)"),
    Phenomenon("second-order conditioning", "conditioning_second_order", "test_blue", "test_blue_control", "color",
               +1, "A cue paired with a trained cue, never with shock, comes to suppress too (Rizley & Rescorla "
               "1972, J Comp Physiol Psychol 81:1; rats)"),
)


def verdict(lo: float, hi: float, p: float, sign: int) -> str:
    """``shown`` / ``opposite``: the paired difference's interval ``[lo, hi]`` excludes 0 on
    the side the rat result predicts (``sign``) / on the other, and the Wilcoxon p < 0.05,
    the same evidence asked of both directions; else ``not shown``."""
    if not (math.isfinite(lo) and math.isfinite(hi) and p < 0.05):
        return "not shown"
    if sign * lo > 0 and sign * hi > 0:
        return "shown"
    if sign * lo < 0 and sign * hi < 0:
        return "opposite"
    return "not shown"


def weight_at(run, phase: str, cue: str) -> float:
    """The weight from ``cue`` onto ``avoid`` at the end of ``phase`` (``PHASE:third``: of
    the whole phase): a test phase's is the weight it was tested with."""
    return float(run.summary["phases"][phase.partition(":")[0]]["plastic_weights_end"][f"{cue}->avoid"])


def effect(ph: Phenomenon, runs: dict, measure: str = "avoidances") -> dict | None:
    """The phenomenon's numbers for one rule's runs (``{seed: run}``), or None without runs:
    by the avoidances per minute (``measure = "avoidances"``, the behaviour) or by the
    design's cue weight onto ``avoid`` (``"weight"``: what the rule learned, read at the
    same two phases)."""
    from ...analysis.stats import describe, paired
    from ...core.seeding import rng

    if not runs:
        return None
    seeds = sorted(runs)
    if measure == "weight":
        a = np.array([weight_at(runs[s], ph.design, ph.cue) for s in seeds])
        b = np.array([weight_at(runs[s], ph.control, ph.cue) for s in seeds])
    else:
        a = np.array([per_minute(runs[s], ph.design, ph.count) for s in seeds])
        b = np.array([per_minute(runs[s], ph.control, ph.count) for s in seeds])
    stream = f"conditioning/{ph.name}/{rule_of(runs[seeds[0]])}" + ("/weight" if measure == "weight" else "")
    d = paired(a, b, rng(0, stream + "/paired"))
    return {"seeds": seeds, "design": describe(a, rng(0, stream + "/design")),
            "control": describe(b, rng(0, stream + "/control")), "paired": d,
            "verdict": verdict(d.ci_low, d.ci_high, d.wilcoxon_p, ph.sign)}


def _cell(e: dict | None, fmt: str = "{:.2f}") -> str:
    if e is None:
        return "not run"
    d, a, b = e["paired"], e["design"], e["control"]
    f, sf = fmt.format, fmt.replace("{:", "{:+").format
    partial = f"**partial: {len(e['seeds'])} of {SEEDS} seeds**; " if len(e["seeds"]) < SEEDS else ""
    # the signed-rank test drops zero differences: with none left it has nothing to rank
    p = "no test (every difference 0)" if math.isnan(d.wilcoxon_p) and d.n else f"p = {d.wilcoxon_p:.3g}"
    return (f"{partial}**{e['verdict']}**: {f(a.median)} vs {f(b.median)}; difference {sf(d.median_difference)} "
            f"[{sf(d.ci_low)}, {sf(d.ci_high)}], {p} (seeds {_seeds(e['seeds'])})")


def _seeds(seeds: list[int]) -> str:
    return f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ",".join(map(str, seeds))


def table(found: dict) -> list[str]:
    """The phenomena table: one row each, a cell per rule."""
    lines = ["| phenomenon | the rat result | measure (avoidances / min): design vs control | "
             + " | ".join(f"{RULES[r]} rule" for r in RULES) + " |",
             "|---|---|---|" + "---|" * len(RULES)]
    for ph in PHENOMENA:
        cells = [_cell(effect(ph, found.get((ph.experiment, ph.instrumental, r), {}))) for r in RULES]
        which = "colour-caused" if ph.count == "color" else "all"
        lines.append(f"| {ph.name} | {ph.rat} | {which}: `{ph.design}` vs `{ph.control}` "
                     f"(`{ph.experiment}`) | " + " | ".join(cells) + " |")
    return lines


def weight_table(found: dict) -> list[str]:
    """The same designs read in the weights: per phenomenon, the design's cue weight onto
    ``avoid`` at the design's phase against the control's, the same statistics and
    verdict rule as the behaviour's."""
    lines = ["| phenomenon | cue weight onto `avoid`: design vs control | "
             + " | ".join(f"{RULES[r]} rule" for r in RULES) + " |",
             "|---|---|" + "---|" * len(RULES)]
    for ph in PHENOMENA:
        cells = [_cell(effect(ph, found.get((ph.experiment, ph.instrumental, r), {}), "weight"), "{:.3f}")
                 for r in RULES]
        lines.append(f"| {ph.name} | `{ph.cue}`: end of `{ph.design.partition(':')[0]}` vs end of "
                     f"`{ph.control.partition(':')[0]}` | " + " | ".join(cells) + " |")
    return lines


def bump_table(found: dict) -> list[str]:
    """The bumps of every phase, per design and rule: median [min-max] over the seeds."""
    lines = ["| design | rule | bumps per phase: median [min-max] over the seeds |", "|---|---|---|"]
    for (exp, instr, rule), runs in sorted(found.items()):
        first = runs[min(runs)]
        cells = []
        for name in first.summary["phases"]:
            n = [r.summary["phases"][name]["bumper_contacts"] for r in runs.values()]
            cells.append(f"`{name}` {int(np.median(n))} [{min(n)}-{max(n)}]")
        what = f"`{exp}`" + (" (instrumental)" if instr else "")
        lines.append(f"| {what} | {RULES[rule]} | " + ", ".join(cells) + " |")
    return lines


def no_rise_before_first_bump(run, label: str = "color_red->avoid") -> bool:
    """Whether ``label``'s weight in ``training`` never rose above its start before the
    first bump (up to the tick that reports it): the weight climbs at the bumps, in steps,
    not from the cue alone.  Oja's rule holds it unchanged there; the error rule's decay
    may lower it."""
    ph = run.phase("training")
    w = ph.column("plastic_weights", label)
    until = rows_until_first_bump(np.flatnonzero(ph.stream("bumper_contact") > 0), len(w))
    return bool(np.all(w[:until] <= w[0]))


def acquisition_rows(found: dict) -> list[str]:
    """Acquisition seed by seed: the red weight after training (and whether it rose only
    at the bumps, :func:`no_rise_before_first_bump`), test red-zone entries against
    control's, test colour avoidances."""
    lines = ["| variant | rule | seed | red -> avoid after training | no rise before the first bump | red-zone "
             "entries test / control | colour avoidances in test |", "|---|---|---|---|---|---|---|"]
    for instr in (False, True):
        for rule in RULES:
            for seed, run in sorted(found.get(("conditioning_acquisition", instr, rule), {}).items()):
                ph = run.summary["phases"]
                w = ph["training"]["plastic_weights_end"].get("color_red->avoid", math.nan)
                held = no_rise_before_first_bump(run)
                lines.append(f"| {'instrumental' if instr else 'Pavlovian'} | {RULES[rule]} | {seed} | {w:.3f} | "
                             f"{held} | {ph['test']['red_zone_entries']} / {ph['control']['red_zone_entries']} | "
                             f"{ph['test']['avoidances'].get('color', 0)} |")
    return lines


def extinction_rows(found: dict) -> list[str]:
    """Extinction seed by seed, per rule: avoidances per minute in the first and the last
    third of extinction and of its frozen control, the fade ``last / first`` (the issue's
    measure: <= 1/2 with the interval excluding 1 is a fade), the red weight before and
    after; then per rule the median fade with its bootstrap 95% interval; and the renewal
    test back in A against the test after extinction in A, by cause (colour, place)."""
    from ...analysis.stats import describe
    from ...core.seeding import rng

    lines = ["| rule | seed | extinction: first / last third (per min) | control: first / last third | fade "
             "last / first | red -> avoid before / after extinction | renewal test in A: colour + place "
             "avoidances | test after extinction in A: colour + place |", "|---|---|---|---|---|---|---|---|"]
    fades = {}
    for rule in RULES:
        for seed, run in sorted(found.get(("conditioning_extinction", False, rule), {}).items()):
            f, last = (per_minute(run, f"extinction:{t}", "all") for t in ("first", "last"))
            cf, cl = (per_minute(run, f"extinction_control:{t}", "all") for t in ("first", "last"))
            fade = last / f if f > 0 else math.nan
            fades.setdefault(rule, []).append(fade)
            ph = run.summary["phases"]
            w0 = ph["acquisition"]["plastic_weights_end"].get("color_red->avoid", math.nan)
            w1 = ph["extinction"]["plastic_weights_end"].get("color_red->avoid", math.nan)
            by = [ph[name]["avoidances"] for name in ("test_renewal", "test_extinguished")]
            lines.append(f"| {RULES[rule]} | {seed} | {f:.2f} / {last:.2f} | {cf:.2f} / {cl:.2f} | {fade:.2f} | "
                         f"{w0:.3f} / {w1:.3f} | " + " | ".join(f"{b.get('color', 0)} + {b.get('place', 0)}"
                                                                for b in by) + " |")
    lines += ["", "| rule | seeds | fade last / first: median | 95% CI of the median | seeds at <= 1/2 |",
              "|---|---|---|---|---|"]
    for rule, values in fades.items():
        v = np.array([x for x in values if math.isfinite(x)])
        if not len(v):
            lines.append(f"| {RULES[rule]} | 0 | no seed avoided in the first third | | |")
            continue
        d = describe(v, rng(0, f"conditioning/extinction_fade/{rule}"))
        lines.append(f"| {RULES[rule]} | {len(v)} of {len(values)} | {d.median:.2f} | [{d.ci_low:.2f}, "
                     f"{d.ci_high:.2f}] | {int(np.sum(v <= 0.5))} |")
    return lines


README_BEGIN = "<!-- conditioning table: made by python -m snn_rat.tasks.closed_loop.conditioning --readme -->"
README_END = "<!-- end of the conditioning table -->"


def verdicts(found: dict, command: str) -> list[str]:
    """The short table for the README: each phenomenon's verdict per rule, in the behaviour
    and in the learned weights, with its seeds."""
    from ...core.provenance import package_commit

    at = package_commit()
    lines = [README_BEGIN, "", f"Made by `{command}`" + (f" at commit {at}" if at else "")
             + "; the numbers behind each verdict: `docs/results/conditioning.md`.  Each cell: the verdict in "
             "the robot's avoidances, then in the cue's learned weight onto `avoid`.", "",
             "| phenomenon (rats show it) | " + " | ".join(f"{RULES[r]} rule: behaviour; weights" for r in RULES)
             + " |", "|---|" + "---|" * len(RULES)]
    for ph in PHENOMENA:
        cells = []
        for r in RULES:
            runs = found.get((ph.experiment, ph.instrumental, r), {})
            e, w = effect(ph, runs), effect(ph, runs, "weight")
            n = 0 if e is None else len(e["seeds"])
            seeds = f"{n} seeds" if n >= SEEDS else f"partial: {n} of {SEEDS} seeds"
            cells.append("not run" if e is None else f"{e['verdict']}; {w['verdict']} ({seeds})")
        lines.append(f"| {ph.name} | " + " | ".join(cells) + " |")
    return lines + ["", README_END]


def replace_block(path: Path, block: list[str]) -> None:
    """Put ``block`` between the README's markers (refused when they are missing)."""
    from .tables import write_table

    text = path.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise ValueError(f"{path}: no conditioning table block (the lines {README_BEGIN!r} ... {README_END!r})")
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    write_table(str(path), [], [head.rstrip("\n") + "\n\n" + "\n".join(block) + tail.rstrip("\n")])


def document(found: dict, command: str) -> list[str]:
    """The whole Markdown file from the runs :func:`collect` found: provenance, the
    phenomena, acquisition and extinction seed by seed, the bumps."""
    from ...core.provenance import package_commit

    at = package_commit()
    head = ["# The conditioning battery: rat phenomena and the two learning rules", "",
            f"Made by `{command}`" + (f" at commit {at}" if at else "") + " from the complete runs of the "
            "sweep folders named (designs: `experiments/conditioning_*.toml`; measures and verdicts: "
            "`snn_rat/tasks/closed_loop/conditioning.py`).  A cell gives the design's and the control's median "
            "avoidances per minute, the paired difference's median with its bootstrap 95% interval, and the "
            "Wilcoxon signed-rank p; a design with no runs is *not run*.", ""]
    return (head + table(found) + ["", "## Acquisition, seed by seed", ""] + acquisition_rows(found)
            + ["", "## The same designs read in the learned weights", "",
               "What each rule learned, apart from whether the robot's behaviour shows it: the design's cue "
               "weight onto `avoid` where the behaviour is compared (a weight can differ while the behaviour "
               "cannot, below the threshold of `avoid` or above the weight at which every cue spike fires it).", ""]
            + weight_table(found)
            + ["", "## Extinction, seed by seed", ""] + extinction_rows(found)
            + ["", "## The bumps of every phase", ""] + bump_table(found))


def main(argv=None) -> int:
    import argparse

    from ...results.store import RunError
    from .tables import out_refused, write_table

    prog = "python -m snn_rat.tasks.closed_loop.conditioning"
    ap = argparse.ArgumentParser(prog=prog, description="The conditioning battery's table from its sweep folders")
    ap.add_argument("sweeps", nargs="+", help="sweep folders of experiments/conditioning_*.toml")
    ap.add_argument("--out", help="write the table as Markdown to this file (refused if it exists, unless --force)")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--readme", help="also put the verdicts into this README's conditioning table block")
    args = ap.parse_args(argv)
    if out_refused(args):
        return 2
    missing = [f for f in args.sweeps if not (Path(f) / "runs").is_dir()]
    if missing:
        print(f"{prog}: error: {', '.join(missing)}: not a sweep folder (no runs/ in it)", file=sys.stderr)
        return 2
    command = " ".join([prog, *args.sweeps] + (["--out", args.out] if args.out else [])
                       + (["--readme", args.readme] if args.readme else []))
    try:
        found = collect(args.sweeps)
        lines = document(found, command)
        if args.readme:
            replace_block(Path(args.readme), verdicts(found, command))
    except (RunError, KeyError, ValueError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if args.out:
        write_table(args.out, [], lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
