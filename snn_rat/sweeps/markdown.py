"""A sweep folder as a Markdown result file: ``snn-rat report SWEEP_DIR -o FILE.md``.

The file is made from what the sweep folder holds, nothing else, so that the same
folder always gives the same tables:

- its head: the ``snn-rat sweep`` command that made the folder, rebuilt from what
  ``sweep.json`` records (the experiment, the seeds, ``--set`` and ``--vary``; the number
  of workers, the scheduler and ``--run-figures`` change no result and are not kept); the
  commit the runs were made at, when their folders record one (else it says so, with the
  package version each ``run.json`` keeps); the ``snn-rat report`` command that wrote the
  file, and the commit of the package that wrote it when it runs from a git checkout;
- per grid point, a table of the task's headline outcomes (every outcome when the task
  names none) with n, median, mean and the bootstrap 95% CI of the median, and a table of
  the paired phase comparisons of those outcomes (median difference, its CI, Wilcoxon p),
  as ``sweep.json`` holds them (:mod:`.statistics`);
- per grid point whose runs' summaries hold the cost report (``phases.<name>.cost``,
  :mod:`snn_rat.analysis.cost`), a table of its metrics per phase: the median over the
  complete runs (``sweep.json``) and their range, the smallest and largest value
  (``results.csv``).

A folder that is not a sweep, or a ``sweep.json`` that lacks a key, is refused naming
the file and the key (:class:`ReportError`, exit 2).  So is a sweep that is not finished
(runs missing, stopped or failed), unless ``partial``: its file then says ``partial: k of
n runs`` under the title.  A ``sweep.json`` that disagrees with ``results.csv`` about how
many runs are complete is out of date and refused.  An existing output is replaced only
with ``force``; the file is written atomically (a temporary file beside it, then
``os.replace``).
"""

from __future__ import annotations

import csv
import json
import math
import shlex
from collections import Counter
from dataclasses import dataclass
from itertools import groupby
from pathlib import Path

from ..core.provenance import package_commit
from ..results import atomic_write
from .folder import LOCK, MARKER
from .cost_table import cost_lines
from .orchestrate import RESULTS_FILE
from .statistics import SWEEP_FILE

SWEEP_KEYS = ("experiment", "seeds", "vary", "set", "runs", "runs_complete", "bootstrap", "headline", "pairs",
              "points")
POINT_KEYS = ("label", "values", "seeds", "runs_complete", "outcomes", "paired")
RESULTS_COLUMNS = ("label", "seed", "status", "run")
COMMIT_KEYS = ("commit", "git_commit", "git")   # where a run folder may record its commit
AUTOMATIC_SET = "parallel=false"                # added by the sweep's plan when not given


class ReportError(ValueError):
    """A folder that cannot be reported: not a sweep, a file or key missing, a sweep not
    finished (without ``partial``), or an output that must not be replaced."""


@dataclass
class SweepRecord:
    """What a sweep folder holds for its report: ``sweep.json`` as read, one row of
    ``results.csv`` per run, and the commits and package versions the run folders record
    (``runs_found``: how many run folders hold a readable ``run.json``)."""

    folder: Path
    info: dict
    rows: list[dict]
    commits: dict[str, int]
    versions: dict[str, int]
    runs_found: int


@dataclass
class Written:
    """A report written: its path, the grid points, and runs complete of runs."""

    path: Path
    points: int
    runs_complete: int
    runs: int


# ----------------------------------------------------------------------- reading

def read_json_file(path: Path) -> dict:
    """A JSON object from ``path``; a missing or unreadable file named in the error."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReportError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReportError(f"{path}: cannot be read: {exc}") from None
    if not isinstance(data, dict):
        raise ReportError(f"{path}: not a JSON object")
    return data


def require_keys(d: dict, keys, where: str) -> None:
    """Every key of ``keys`` in ``d``, else an error naming ``where`` and the first missing."""
    for k in keys:
        if k not in d:
            raise ReportError(f"{where}: no {k!r} key")


def read_sweep_json(folder: Path) -> dict:
    """``sweep.json`` of ``folder`` with every key a report needs, each point's included."""
    path = folder / SWEEP_FILE
    if not path.exists():
        if (folder / MARKER).exists():
            raise ReportError(f"{folder}: a sweep folder without {SWEEP_FILE}: the sweep has not written its "
                              f"statistics (run its snn-rat sweep command again to finish it)")
        raise ReportError(f"{folder}: not a sweep folder (no {SWEEP_FILE}, no {MARKER})")
    info = read_json_file(path)
    require_keys(info, SWEEP_KEYS, str(path))
    if not isinstance(info["points"], list) or not info["points"]:
        raise ReportError(f"{path}: 'points' holds no grid point")
    for i, p in enumerate(info["points"]):
        if not isinstance(p, dict):
            raise ReportError(f"{path}: points[{i}] is not an object")
        require_keys(p, POINT_KEYS, f"{path}: points[{i}]")
    return info


def read_results_csv(folder: Path) -> list[dict]:
    """The rows of ``results.csv`` of ``folder`` (one per run), with the columns a report needs."""
    path = folder / RESULTS_FILE
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            columns = reader.fieldnames or []
    except FileNotFoundError:
        raise ReportError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ReportError(f"{path}: cannot be read: {exc}") from None
    for c in RESULTS_COLUMNS:
        if c not in columns:
            raise ReportError(f"{path}: no {c!r} column")
    return rows


def run_commit(run_json: dict, config: dict) -> str | None:
    """The commit a run folder records, if any: ``commit``, ``git_commit`` or ``git`` (a
    string, or an object with a ``commit``) in ``run.json``, in a ``provenance`` object of
    ``run.json``, or in one of ``config.json``."""
    for holder in (run_json, run_json.get("provenance"), config.get("provenance")):
        if not isinstance(holder, dict):
            continue
        for k in COMMIT_KEYS:
            v = holder.get(k)
            if isinstance(v, dict):
                v = v.get("commit")
            if isinstance(v, str) and v:
                return v
    return None


def json_or_empty(path: Path) -> dict:
    """A JSON object from ``path``, or ``{}`` when it is missing, unreadable or not an object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def run_provenance(folder: Path, rows: list[dict]) -> tuple[Counter, Counter, int]:
    """Over the run folders of ``rows``: how many runs record each commit and each package
    version, and how many run folders hold a readable ``run.json``."""
    commits, versions, found = Counter(), Counter(), 0
    for row in rows:
        run_json = json_or_empty(folder / row["run"] / "run.json")
        if run_json:
            found += 1
            commits.update(filter(None, [run_commit(run_json, json_or_empty(folder / row["run"] / "config.json"))]))
            versions.update([run_json["version"]] if isinstance(run_json.get("version"), str) else [])
    return commits, versions, found


def load_sweep(folder: str | Path, partial: bool = False) -> SweepRecord:
    """Read a sweep folder for its report; refuse one that is not a sweep, lacks a file or
    key, disagrees with itself, or (unless ``partial``) is not finished."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder" if folder.exists() else f"{folder}: no such folder")
    info = read_sweep_json(folder)
    rows = read_results_csv(folder)
    runs, done = int(info["runs"]), int(info["runs_complete"])
    complete_rows = sum(r["status"] == "complete" for r in rows)
    if len(rows) != runs or complete_rows != done:
        raise ReportError(f"{folder}: {SWEEP_FILE} counts {done} of {runs} runs complete, {RESULTS_FILE} "
                          f"{complete_rows} of {len(rows)}: {SWEEP_FILE} is out of date (run the sweep's "
                          f"command again to bring it up to date)")
    if done < runs and not partial:
        statuses = Counter(r["status"].split(":", 1)[0] for r in rows if r["status"] != "complete")
        what = ", ".join(f"{n} {s}" for s, n in statuses.items())
        raise ReportError(f"{folder}: incomplete sweep: {runs - done} of {runs} runs not complete ({what}); "
                          f"finish it with the same snn-rat sweep command, or pass --partial to report the "
                          f"{done} complete")
    commits, versions, found = run_provenance(folder, rows)
    return SweepRecord(folder, info, rows, commits, versions, found)


# ----------------------------------------------------------------------- the head

def seeds_text(seeds) -> str:
    """Seeds as ``--seeds`` takes them: ``[0, 1, 2, 5]`` -> ``0-2,5``."""
    parts = []
    for _, group in groupby(enumerate(sorted({int(s) for s in seeds})), lambda t: t[1] - t[0]):
        run = [s for _, s in group]
        parts.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return ",".join(parts)


def experiment_text(experiment: str) -> str:
    """The experiment as the command names it: a file under the current folder by its
    relative path; a file elsewhere that is byte for byte a bundled experiment (a sweep made
    from another checkout) by the bundled file's path under the current folder, else by its
    bundled name; a name or any other path as recorded."""
    p = Path(experiment)
    if not p.is_absolute():
        return experiment
    if p.is_relative_to(Path.cwd()):
        return str(p.relative_to(Path.cwd()))
    twin = bundled_twin(p)
    if twin is None:
        return experiment
    return str(twin.relative_to(Path.cwd())) if twin.is_relative_to(Path.cwd()) else twin.stem


def bundled_twin(path: Path) -> Path | None:
    """The bundled experiment file of ``path``'s name if it holds the same bytes (None when
    either is missing or they differ)."""
    from ..core.resources import data_dir

    twin = (data_dir("experiments") / path.name).resolve()
    try:
        return twin if twin.read_bytes() == path.read_bytes() else None
    except OSError:
        return None


def sweep_command(info: dict, out: str) -> str:
    """The ``snn-rat sweep`` command that makes the sweep ``sweep.json`` describes into
    ``out``.  ``parallel=false`` is left out: the sweep's plan adds it whenever it is not
    given, and it is not part of a run's config hash, so the command makes the same runs."""
    words = ["snn-rat", "sweep", experiment_text(str(info["experiment"])), "--seeds", seeds_text(info["seeds"])]
    for s in info["set"]:
        if str(s).replace(" ", "") != AUTOMATIC_SET:
            words += ["--set", str(s)]
    for key, values in info["vary"].items():
        words += ["--vary", f"{key}={','.join(str(v) for v in values)}"]
    words += ["--out", out]
    return " ".join(shlex.quote(w) for w in words)


def counted(d: dict[str, int], what: str) -> str:
    """``{"a": 3}`` -> ``a``; ``{"a": 3, "b": 1}`` -> ``a (3 runs), b (1 run)``."""
    if len(d) == 1:
        return f"{what} `{next(iter(d))}`"
    return f"{what}s " + ", ".join(f"`{k}` ({n} run{'s' if n != 1 else ''})" for k, n in d.items())


def commit_line(rec: SweepRecord) -> str:
    """What the run folders say of the commit they were made at."""
    if rec.commits:
        return f"Runs made at {counted(rec.commits, 'commit')}."
    if not rec.runs_found:
        return "Runs made at: commit not recorded (the sweep folder holds no run folder to read it from)."
    version = f"; each `run.json` records {counted(rec.versions, 'package version')}" if rec.versions else ""
    return f"Runs made at: commit not recorded (the run folders keep none{version})."


def head_lines(rec: SweepRecord, command: str) -> list[str]:
    """The title and the provenance lines of the report."""
    info = rec.info
    runs, done = int(info["runs"]), int(info["runs_complete"])
    title = f"# Sweep of {experiment_text(str(info['experiment']))}, seeds {seeds_text(info['seeds'])}"
    lines = [title, ""]
    if done < runs:
        lines += [f"**partial: {done} of {runs} runs** (the statistics are over the complete runs only; "
                  f"{runs - done} missing, stopped or failed)", ""]
    at = package_commit()
    lines += [f"Sweep: `{sweep_command(info, str(rec.folder))}` (as `{SWEEP_FILE}` records it; the workers "
              "and figures asked for change no result and are not recorded).", "",
              commit_line(rec), "",
              f"Written by `{command}`" + (f" at commit `{at}`" if at else "")
              + f" from the sweep folder's `{SWEEP_FILE}`; regenerate it with the same command "
              f"(`--force` to replace this file), do not edit it.", ""]
    b = info["bootstrap"]
    lines += [f"Per grid point: each outcome over the seeds, with its median, mean and the bootstrap "
              f"{b.get('level', 0.95):.0%} CI of the {b.get('statistic', 'median')} ({b.get('resamples', '?')} "
              f"resamples, seed {b.get('seed', '?')}); per paired phases (the same seed's two phases), the "
              f"median of the differences, its CI and the Wilcoxon signed-rank p.", ""]
    return lines


# ----------------------------------------------------------------------- the tables

def number(v) -> str:
    """A statistic as the tables show it: 4 significant digits, ``-`` for none or NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    return f"{v:.4g}"


def shown_outcomes(info: dict, point: dict) -> list[str]:
    """The outcomes a point's table shows: the headline ones it holds, or every one when
    the task names none."""
    headline = [k for k in info["headline"] if k in point["outcomes"]]
    return headline or list(point["outcomes"])


def point_lines(info: dict, point: dict) -> list[str]:
    """One grid point's section: its heading, its outcomes' table and its paired table."""
    values = ", ".join(f"`{k}` = {v}" for k, v in point["values"].items())
    done = int(point["runs_complete"])
    runs = f"{done} complete run{'s' if done != 1 else ''}" + (f", seeds {seeds_text(point['seeds'])}" if done else "")
    lines = [f"## {point['label']}", "", (f"{values}; " if values else "") + runs + ".", ""]
    shown = shown_outcomes(info, point)
    if not done:
        return lines + ["No complete run: no statistics.", ""]
    if not shown:
        return lines + ["The runs' summaries hold no numeric outcome.", ""]
    level = f"{info['bootstrap'].get('level', 0.95):.0%}"
    lines += [f"| outcome | n | median | mean | {level} CI of the median |", "|---|---|---|---|---|"]
    for k in shown:
        o = point["outcomes"][k]
        lines.append(f"| `{k}` | {o.get('n', 0)} | {number(o.get('median'))} | {number(o.get('mean'))} | "
                     f"[{number(o.get('ci_low'))}, {number(o.get('ci_high'))}] |")
    paired = []
    for pair, sub in point["paired"].items():
        a = pair.split("-", 1)[0]
        names = [k[len(f"phases.{a}."):] for k in shown if k.startswith(f"phases.{a}.")]
        for name in names or list(sub):
            o = sub.get(name)
            if o is not None:
                paired.append(f"| {pair.replace('-', ' - ', 1)} | `{name}` | {o.get('n', 0)} | "
                              f"{number(o.get('median_difference'))} | [{number(o.get('ci_low'))}, "
                              f"{number(o.get('ci_high'))}] | {number(o.get('wilcoxon_p'))} |")
    if paired:
        lines += ["", f"| paired phases | outcome | n | median difference | {level} CI | Wilcoxon p |",
                  "|---|---|---|---|---|---|", *paired]
    return lines + [""]


def report_markdown(rec: SweepRecord, command: str) -> str:
    """The whole result file of a sweep record: its head, then one section per grid point."""
    lines = head_lines(rec, command)
    for point in rec.info["points"]:
        lines += point_lines(rec.info, point)
        lines += cost_lines(rec.rows, point)
    return "\n".join(lines).rstrip("\n") + "\n"


# ----------------------------------------------------------------------- writing

def check_output(path: Path, folder: Path, force: bool) -> None:
    """Refuse an output that is a folder, a file of the sweep itself, or (without
    ``force``) a file that exists."""
    if path.name in ("", ".", ".."):
        raise ReportError(f"{str(path)!r} is not a file name")
    if path.is_dir():
        raise ReportError(f"{path} is a folder, not a file")
    own = [folder / n for n in (SWEEP_FILE, RESULTS_FILE, MARKER, LOCK)]
    inside = [folder / "runs", folder / "figures"]
    resolved = path.resolve()
    if resolved in [p.resolve() for p in own] or any(d.resolve() in resolved.parents for d in inside):
        raise ReportError(f"{path} is a file of the sweep {folder} being read; refusing to write over it")
    if (path.exists() or path.is_symlink()) and not force:
        raise ReportError(f"{path} exists; use --force to replace it")


def report_command(folder: str | Path, out: str | Path, partial: bool) -> str:
    """The ``snn-rat report`` command line that writes this file (``--force``, which
    changes nothing in it, left out)."""
    words = ["snn-rat", "report", str(folder), "-o", str(out)] + (["--partial"] if partial else [])
    return " ".join(shlex.quote(w) for w in words)


def write_report(folder: str | Path, out: str | Path, *, force: bool = False, partial: bool = False,
                 command: str | None = None) -> Written:
    """Write the Markdown result file of the sweep folder ``folder`` to ``out``
    (atomically); ``command`` is the command line the file says wrote it (default: the
    ``snn-rat report`` command of these arguments).  Raises :class:`ReportError` before
    anything is written for a folder that cannot be reported or an output that must not
    be replaced."""
    folder, out_path = Path(folder), Path(out)
    check_output(out_path, folder, force)
    rec = load_sweep(folder, partial)
    text = report_markdown(rec, command or report_command(folder, out, partial))
    atomic_write(out_path, lambda fh: fh.write(text.encode("utf-8")))
    return Written(out_path, len(rec.info["points"]), int(rec.info["runs_complete"]), int(rec.info["runs"]))

