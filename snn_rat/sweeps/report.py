"""The sweep's text: what ``snn-rat sweep`` prints.

:func:`summary_lines` gives, per grid point, the task's headline outcomes with their
median and 95% CI and the paired tests (median difference, CI, Wilcoxon p);
:func:`main_log` prints a progress line to stderr.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .orchestrate import SweepResult

PAIRED_SHOWN = ("red_zone_entries", "avoidances.color")


def summary_lines(result: SweepResult) -> list[str]:
    """Per point: the headline outcomes' median and CI, and the paired tests."""
    lines = []
    for st in result.stats:
        head = f"{st['label']} ({st['runs_complete']} runs)"
        lines.append(head)
        for k in result.headline:
            o = st["outcomes"].get(k)
            if o and o["n"]:
                lines.append(f"  {k}: median {o['median']:.4g}, 95% CI [{o['ci_low']:.4g}, {o['ci_high']:.4g}]")
        for pair, sub in st["paired"].items():
            for name in PAIRED_SHOWN:
                o = sub.get(name)
                if o and o["n"]:
                    lines.append(f"  {pair} {name}: median difference {o['median_difference']:.4g}, "
                                 f"95% CI [{o['ci_low']:.4g}, {o['ci_high']:.4g}], Wilcoxon p = {o['wilcoxon_p']:.3g}")
    return lines


def main_log(line: str) -> None:
    """A progress line, to stderr at once."""
    print(line, file=sys.stderr, flush=True)
