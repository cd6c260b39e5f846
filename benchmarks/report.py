"""What the benchmarks share: the commit they ran at, and a printed measurement kept as a
Markdown file headed by the command that made it.

``Tee`` prints as the benchmark goes and keeps every line; :func:`write_markdown` writes
them under ``# title``, the command, the commit and the machine, inside a code block, as
printed.  It refuses a file that exists (nothing saved is overwritten) and writes by
renaming a finished temporary file, so a cut-short benchmark leaves no half file.
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path


def commit() -> str:
    """The checkout's short commit, with ``+changes`` when its tracked files differ from it."""
    here = Path(__file__).parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=here, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=here, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")


def sweeps_of(runs) -> list[str]:
    """``runs of: <snn-rat sweep ...>`` for each sweep folder the run folders
    (``SWEEP/runs/POINT/seed-N``) come from, rebuilt from its ``sweep.json``."""
    import json

    from snn_rat.sweeps.markdown import sweep_command

    lines = []
    for folder in sorted({Path(os.path.abspath(r)).parents[2] for r in runs}):
        if (folder / "sweep.json").is_file():
            info = json.loads((folder / "sweep.json").read_text())
            lines.append(f"runs of: {sweep_command(info, os.path.relpath(folder))}")
    return lines


def run_name(path) -> str:
    """``seed-N``, or ``SWEEP/seed-N`` when the run is in a sweep folder (runs of several
    sweeps side by side)."""
    p = Path(path)
    return f"{p.parents[2].name}/{p.name}" if len(p.parts) >= 4 and p.parent.parent.name == "runs" else p.name


def check_new(out: Path | None) -> None:
    """Exit with a message naming ``out`` if it exists (before any measuring)."""
    if out is not None and out.exists():
        sys.exit(f"{out}: exists; give a new file (nothing saved is overwritten)")


class Tee:
    """``print`` that also keeps the lines."""

    def __init__(self):
        self.lines: list[str] = []

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.extend(str(text).split("\n"))


def write_markdown(out: Path, title: str, lines: list[str], note: str = "", speed: bool = True) -> None:
    """``lines`` as printed, under ``title``, the command line and the commit (and, for a
    measurement of speed, that only figures of one file compare)."""
    cmd = "python " + " ".join(shlex.quote(a) for a in [os.path.relpath(sys.argv[0])] + sys.argv[1:])
    head = (f"# {title}\n\nMade by `{cmd}` at commit `{commit()}` on {platform.machine()} with "
            f"{os.cpu_count()} cores; regenerate it with the same command (to a new file), do not edit it."
            + (" Machines of one kind differ up to 2.5x in speed between days: compare only figures from one file."
               if speed else "") + "\n")
    text = head + (f"\n{note}\n" if note else "") + "\n```\n" + "\n".join(lines).rstrip() + "\n```\n"
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, out)
