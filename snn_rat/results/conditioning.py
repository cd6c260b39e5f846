"""The conditioning battery's runs (``experiments/conditioning_*.toml`` swept over seeds,
one or both circuits): a run's learning rule and variant, and the complete runs of sweep
folders grouped by design, variant and rule, one set-up per group.  The table
(:mod:`snn_rat.tasks.closed_loop.conditioning`) and the figures
(:mod:`snn_rat.plots.conditioning`) read them through :func:`collect` and count a phase's
avoidances per minute with :func:`per_minute`."""

from __future__ import annotations

from pathlib import Path

from .store import load_run

RULES = {"oja": "Oja", "error": "error-driven"}


def rule_of(run) -> str:
    """The run's learning rule (its circuit's plastic synapses share one)."""
    rules = {p.get("rule", "oja") for p in run.config["circuit"].get("plastic", [])}
    if len(rules) != 1:
        raise ValueError(f"{run.path}: the battery's circuits learn by one rule (got {sorted(rules)})")
    return rules.pop()


def instrumental(run) -> bool:
    """Acquisition trained with the robot acting on every motor neuron."""
    phases = run.config["experiment"]["phases"]
    return "training" in phases and not phases["training"].get("unbind")


def setup(run) -> str:
    """What a run's result depends on but its seed: the resolved experiment (without its
    seed), arena, robot, circuit and bindings, as one canonical string."""
    import json

    c = run.config
    exp = {k: v for k, v in c["experiment"].items() if k != "seed"}
    return json.dumps([exp] + [c.get(k) for k in ("arena", "robot", "circuit", "bindings")], sort_keys=True)


def same_setup(a, b) -> bool:
    """Whether two runs are of one set-up: by the ``setup_hash`` their ``run.json`` keep
    (:func:`snn_rat.experiment.setup_hash`: paths by file name, keys added since at their
    defaults left out, so runs of two checkouts or versions of one set-up pool), else, for
    runs made before it was kept, by their resolved configs (:func:`setup`)."""
    ha, hb = a.info.get("setup_hash"), b.info.get("setup_hash")
    return ha == hb if ha and hb else setup(a) == setup(b)


def collect(folders: list[str]) -> dict:
    """Every complete run of the folders: ``{(experiment, instrumental, rule): {seed: run}}``.

    The runs of one key must share one set-up (:func:`same_setup`): a table that pooled, say, two
    circuits of the same rule or two lengths of one design would present a mixture as one
    result, so that is refused, naming the two runs; and so is one seed found twice."""
    out: dict = {}
    first: dict = {}
    for folder in folders:
        for path in sorted(Path(folder).glob("runs/*/seed-*")):
            run = load_run(path)
            if not run.complete:
                continue
            key = (run.config["experiment"]["name"], instrumental(run), rule_of(run))
            seed = int(run.info["seed"])
            if key in first and not same_setup(run, first[key]):
                raise ValueError(f"{path} and {first[key].path}: runs of {key[0]} ({RULES[key[2]]} rule"
                                 f"{', instrumental' if key[1] else ''}) with different set-ups (circuit, "
                                 "design, world or bindings): pass the sweep folders of one")
            if seed in out.get(key, {}):
                raise ValueError(f"{path} and {out[key][seed].path}: seed {seed} of {key[0]} "
                                 f"({RULES[key[2]]} rule) twice")
            first.setdefault(key, run)
            out.setdefault(key, {})[seed] = run
    return out


def per_minute(run, phase: str, count: str) -> float:
    """Avoidance onsets per minute of ``phase``'s scored time; ``PHASE:first`` / ``:last``
    count the events of that third of the phase (from ``events.json``)."""
    name, _, third = phase.partition(":")
    ph = run.summary["phases"][name]
    if third:
        dur = ph["duration_s"] / 3
        lo = 0.0 if third == "first" else 2 * dur
        ev = [e for e in run.events if e["phase"] == name and lo <= e["t"] < lo + dur
              and (count == "all" or e["cause"] == count)]
        return 60.0 * len(ev) / dur
    scored = ph["duration_s"] - ph["scored_from_s"]
    n = ph["avoidances_total"] if count == "all" else ph["avoidances"].get(count, 0)
    return 60.0 * n / scored
