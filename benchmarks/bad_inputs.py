"""Bad inputs to ``snn-rat export nwb|mcap|nir`` and ``snn-rat view``, tried against the real CLI.

Run: ``python benchmarks/bad_inputs.py [--run DIR] [--out docs/BAD_INPUTS.md]``.  Makes one
short real run (``snn-rat run``, 20 s of training and 10 s each of test and control) unless
``--run`` names one, builds every damaged copy of it and every bad command line from it,
runs each command in its own process and prints a markdown table: the case, the command,
its exit code and the first line it wrote on stderr, whether that held a traceback,
whether an output was written for a run that is not whole without ``--partial``, whether
any file of the run it read was changed (every file hashed before and after), and, for a
``--partial`` export, whether the output says which phases it holds.

A row fails when it shows a traceback, an export of a run that is not whole without
``--partial``, a changed file of the run, an exit code other than the one expected, or a
partial output that does not say so; the script exits 1 if any row fails.  ``--out``
writes the table to a file headed by the command and the commit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHORT = ("phases.training.duration_s=20", "phases.test.duration_s=10", "phases.control.duration_s=10")


def snn_rat(*argv: str, cwd: Path, user: int | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """``snn-rat ARGV`` in a new process, this checkout's code first on the path; as uid ``user``
    when given (through ``setpriv``)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "snn_rat", *argv]
    if user is not None:
        env["HOME"] = str(cwd)
        cmd = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups", *cmd]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` by its relative path, with the SHA-256 of its bytes."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def file_digest(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def is_whole(run: Path) -> bool:
    """Whether ``load_run`` calls the folder whole; an unreadable folder is not."""
    from snn_rat.results.store import RunError, load_run

    try:
        return load_run(run).complete
    except (RunError, OSError):
        return False


def says_partial(out: Path) -> str:
    """What a --partial output says of the phases it holds ('' when it says nothing)."""
    if not out.is_file():
        return ""
    head = out.read_bytes()[:16]
    if head.startswith(b"\x89HDF") and out.suffix == ".nwb":
        import pynwb

        with pynwb.NWBHDF5IO(str(out), mode="r") as io:
            nwb = io.read()
            epochs = nwb.epochs.to_dataframe()
            ok = "PARTIAL RUN" in nwb.session_description and "run_complete" in epochs and not epochs[
                "run_complete"].any()
            return f"description + epochs ({', '.join(epochs['phase'])})" if ok else ""
    if head.startswith(b"\x89MCAP"):
        from mcap.reader import make_reader

        with open(out, "rb") as fh:
            for rec in make_reader(fh).iter_metadata():
                if rec.name == "partial_run":
                    return f"metadata partial_run ({rec.metadata['phases']})"
        return ""
    if out.suffix == ".nir":
        from snn_rat.export.nir import decode_metadata, read

        source = decode_metadata(read(out).metadata).get("source", {})
        return "metadata source.partial" if "PARTIAL RUN" in str(source.get("partial", "")) else ""
    text = out.read_text(encoding="utf-8", errors="replace")
    start = text.find("<title>")
    title = text[start + 7:text.find("</title>", start)] if start >= 0 else ""
    return "title" if "PARTIAL RUN" in title else ""


@dataclass
class Case:
    name: str
    argv: list[str]          # with RUN, OUT, TMP as placeholders
    run: str = "run"         # the folder (under TMP) the command reads
    out: str | None = "OUT"  # the output the command would write (placeholders as in argv)
    expect: int = 2
    make: object = None      # make(run_dir, tmp): damages the copy or sets the scene
    user: bool = False       # run as an unprivileged user (a read-only folder means something)


# ------------------------------------------------------------------ damaged copies

def rm(*names):
    def make(run: Path, tmp: Path):
        for n in names:
            (run / n).unlink()
    return make


def write_text(name: str, text: str):
    def make(run: Path, tmp: Path):
        (run / name).write_text(text)
    return make


def status(value: str):
    def make(run: Path, tmp: Path):
        info = json.loads((run / "run.json").read_text())
        info["status"] = value
        (run / "run.json").write_text(json.dumps(info))
    return make


def edit_config(fn):
    def make(run: Path, tmp: Path):
        cfg = json.loads((run / "config.json").read_text())
        fn(cfg)
        (run / "config.json").write_text(json.dumps(cfg))
    return make


def cut_short(phase: str):
    """The phase's file says it was cut short while run.json still says complete."""
    def make(run: Path, tmp: Path):
        from snn_rat.results.store import write_arrays

        path = run / f"phase_{phase}.npz"
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        arrays["complete"] = np.array(False)
        write_arrays(path, arrays)
    return make


def truncate(name: str):
    def make(run: Path, tmp: Path):
        data = (run / name).read_bytes()
        (run / name).write_bytes(data[:len(data) // 2])
    return make


def no_ticks(phase: str):
    def make(run: Path, tmp: Path):
        from snn_rat.results.store import write_arrays

        write_arrays(run / f"phase_{phase}.npz", {"x": np.arange(3)})
    return make


def stray_phase(run: Path, tmp: Path):
    shutil.copy(run / "phase_test.npz", run / "phase_extra.npz")


def only_run_and_config(run: Path, tmp: Path):
    for p in list(run.iterdir()):
        if p.name not in ("run.json", "config.json"):
            shutil.rmtree(p) if p.is_dir() else p.unlink()


def file_at(name: str, text: str = "a file\n"):
    def make(run: Path, tmp: Path):
        (tmp / name).write_text(text)
    return make


def folder_at(name: str):
    def make(run: Path, tmp: Path):
        (tmp / name).mkdir()
    return make


def link_to(name: str, target: str):
    def make(run: Path, tmp: Path):
        (tmp / name).symlink_to(run / target)
    return make


def read_only_folder(name: str):
    def make(run: Path, tmp: Path):
        (tmp / name).mkdir()
        os.chmod(tmp / name, 0o555)
    return make


def cases() -> list[Case]:
    C = Case
    return [
        # the run folder itself
        C("run folder does not exist", ["export", "nwb", "TMP/nowhere", "-o", "OUT.nwb"], run="nowhere",
          out="OUT.nwb"),
        C("run path is a file", ["export", "mcap", "TMP/afile", "-o", "OUT.mcap"], run="afile", out="OUT.mcap",
          make=file_at("afile")),
        C("empty folder, no run.json", ["view", "TMP/empty", "-o", "OUT.html"], run="empty", out="OUT.html",
          make=folder_at("empty")),
        C("run.json corrupt JSON", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb",
          make=write_text("run.json", "{not json")),
        C("run.json without a valid status", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=write_text("run.json", '{"status": "great"}')),
        C("run.json says running", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb", make=status("running")),
        C("run.json says running", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=status("running")),
        C("run.json says interrupted", ["view", "RUN", "-o", "OUT.html"], out="OUT.html", make=status("interrupted")),
        C("run.json says failed", ["export", "nir", "--run", "RUN", "-o", "OUT.nir"], out="OUT.nir",
          make=status("failed")),
        C("config.json corrupt JSON", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb",
          make=write_text("config.json", "[1, 2")),
        C("config.json: experiment not a mapping", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=edit_config(lambda c: c.update(experiment=[1]))),
        C("config.json without its circuit", ["export", "nir", "--run", "RUN", "-o", "OUT.nir"], out="OUT.nir",
          make=edit_config(lambda c: c.pop("circuit"))),
        # a phase or a file its config names is missing
        C("phase_control.npz deleted", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb",
          make=rm("phase_control.npz")),
        C("phase_control.npz deleted", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=rm("phase_control.npz")),
        C("phase_control.npz deleted", ["view", "RUN", "-o", "OUT.html"], out="OUT.html",
          make=rm("phase_control.npz")),
        C("phase_control.npz deleted, default output RUN/view.html", ["view", "RUN"], out="RUN/view.html",
          make=rm("phase_control.npz")),
        C("phase_control.npz deleted", ["export", "nir", "--run", "RUN", "-o", "OUT.nir"], out="OUT.nir",
          make=rm("phase_control.npz")),
        C("phase_training.npz deleted (the first)", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb",
          make=rm("phase_training.npz")),
        C("summary.json deleted", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb", make=rm("summary.json")),
        C("summary.json deleted", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=rm("summary.json")),
        C("summary.json deleted", ["view", "RUN", "-o", "OUT.html"], out="OUT.html", make=rm("summary.json")),
        C("events.json deleted", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb", make=rm("events.json")),
        C("schema.json deleted", ["view", "RUN", "-o", "OUT.html"], out="OUT.html", make=rm("schema.json")),
        C("phase_test.npz cut short, run.json complete", ["export", "mcap", "RUN", "-o", "OUT.mcap"],
          out="OUT.mcap", make=cut_short("test")),
        C("stray phase_extra.npz the config does not name", ["export", "nwb", "RUN", "-o", "OUT.nwb"],
          out="OUT.nwb", make=stray_phase),
        C("stopped before its first phase (run.json, config.json)", ["view", "RUN", "-o", "OUT.html"],
          out="OUT.html", make=only_run_and_config),
        C("stopped before its first phase, --partial", ["export", "mcap", "RUN", "-o", "OUT.mcap", "--partial"],
          out="OUT.mcap", make=only_run_and_config),
        # damaged files
        C("phase_test.npz not a zip file", ["export", "mcap", "RUN", "-o", "OUT.mcap"], out="OUT.mcap",
          make=write_text("phase_test.npz", "not a zip file")),
        C("phase_training.npz truncated", ["view", "RUN", "-o", "OUT.html"], out="OUT.html",
          make=truncate("phase_training.npz")),
        C("phase_test.npz without tick arrays", ["export", "nwb", "RUN", "-o", "OUT.nwb", "--partial"],
          out="OUT.nwb", make=no_ticks("test")),
        C("summary.json corrupt JSON", ["export", "nwb", "RUN", "-o", "OUT.nwb"], out="OUT.nwb",
          make=write_text("summary.json", '{"phases": ')),
        C("events.json not a list", ["view", "RUN", "-o", "OUT.html"], out="OUT.html",
          make=write_text("events.json", '{"t": 1}')),
        # the output
        C("output exists, no --force", ["export", "nwb", "RUN", "-o", "TMP/taken.nwb"], out="TMP/taken.nwb",
          make=file_at("taken.nwb", "keep me\n")),
        C("output is a folder", ["export", "mcap", "RUN", "-o", "TMP/adir", "--force"], out="TMP/adir",
          make=folder_at("adir")),
        C("output's parent is a file", ["export", "mcap", "RUN", "-o", "TMP/afile/run.mcap"],
          out="TMP/afile/run.mcap", make=file_at("afile")),
        C("output's parent is a file", ["view", "RUN", "-o", "TMP/afile/run.html"], out="TMP/afile/run.html",
          make=file_at("afile")),
        C("output's grandparent is a file", ["export", "nwb", "RUN", "-o", "TMP/afile/sub/run.nwb"],
          out="TMP/afile/sub/run.nwb", make=file_at("afile")),
        C("output's parent is a file", ["export", "nir", "--run", "RUN", "-o", "TMP/afile/c.nir"],
          out="TMP/afile/c.nir", make=file_at("afile")),
        C("output in /proc (no one may write)", ["view", "RUN", "-o", "/proc/snn-rat-bad-input.html"],
          out="/proc/snn-rat-bad-input.html"),
        C("read-only output folder, unprivileged user", ["export", "mcap", "RUN", "-o", "TMP/ro/run.mcap"],
          out="TMP/ro/run.mcap", make=read_only_folder("ro"), user=True),
        C("read-only output folder, unprivileged user", ["view", "RUN", "-o", "TMP/ro/run.html"],
          out="TMP/ro/run.html", make=read_only_folder("ro"), user=True),
        C("read-only run folder, default output, unprivileged user", ["view", "RUN"], out="RUN/view.html",
          user=True),
        # the run's own files
        C("-o the run's summary.json, --force", ["view", "RUN", "-o", "RUN/summary.json", "--force"],
          out="RUN/summary.json"),
        C("-o the run's phase_test.npz, --force", ["export", "mcap", "RUN", "-o", "RUN/phase_test.npz", "--force"],
          out="RUN/phase_test.npz"),
        C("-o the run's run.json, --force", ["export", "nwb", "RUN", "-o", "RUN/run.json", "--force"],
          out="RUN/run.json"),
        C("-o the run's config.json, --force", ["export", "nir", "--run", "RUN", "-o", "RUN/config.json",
                                                "--force"], out="RUN/config.json"),
        C("-o a new .npz in the run (load_run would read it)", ["export", "nwb", "RUN", "-o", "RUN/new.npz"],
          out="RUN/new.npz"),
        C("-o one of the run's figures, --force", ["view", "RUN", "-o", "RUN/figures/weight.png", "--force"],
          out="RUN/figures/weight.png"),
        C("-o a link to the run's summary.json, --force", ["view", "RUN", "-o", "TMP/link.html", "--force"],
          out="TMP/link.html", make=link_to("link.html", "summary.json")),
        C("-o the run folder itself, --force", ["export", "mcap", "RUN", "-o", "RUN", "--force"], out="RUN"),
        # the command line
        C("unknown option after the subcommand", ["export", "nwb", "RUN", "-o", "OUT.nwb", "--bogus"],
          out="OUT.nwb"),
        C("unknown option after the subcommand", ["view", "RUN", "--bogus"], out="RUN/view.html"),
        C("extra positional argument", ["export", "mcap", "RUN", "RUN", "-o", "OUT.mcap"], out="OUT.mcap"),
        C("no -o", ["export", "nwb", "RUN"], out=None),
        C("--weight-bits out of range", ["export", "nir", "--weight-bits", "99", "-o", "OUT.nir"], out="OUT.nir"),
        C("--at outside the run", ["export", "nir", "--run", "RUN", "--at", "1e9", "-o", "OUT.nir"], out="OUT.nir"),
        C("--at not a time", ["export", "nir", "--run", "RUN", "--at", "soon", "-o", "OUT.nir"], out="OUT.nir"),
        C("--partial without --run", ["export", "nir", "--partial", "-o", "OUT.nir"], out="OUT.nir"),
        # asked for: --partial writes what the run holds, and says so
        C("phase_control.npz deleted, --partial", ["export", "nwb", "RUN", "-o", "OUT.nwb", "--partial"],
          out="OUT.nwb", expect=0, make=rm("phase_control.npz")),
        C("phase_control.npz deleted, --partial", ["export", "mcap", "RUN", "-o", "OUT.mcap", "--partial"],
          out="OUT.mcap", expect=0, make=rm("phase_control.npz")),
        C("run.json says running, --partial", ["view", "RUN", "-o", "OUT.html", "--partial"], out="OUT.html",
          expect=0, make=status("running")),
        C("summary.json deleted, --partial", ["export", "nir", "--run", "RUN", "-o", "OUT.nir", "--partial"],
          out="OUT.nir", expect=0, make=rm("summary.json")),
    ]


def fill(arg: str, run: Path, tmp: Path) -> str:
    return arg.replace("RUN", str(run)).replace("TMP", str(tmp)).replace("OUT", str(tmp / "out"))


def shown(arg: str) -> str:
    return arg.replace("TMP/", "").replace("OUT", "out")


def first_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("pybullet build time")]
    if not lines:
        return ""
    if lines[0].startswith("usage:") and len(lines) > 1:  # argparse: the usage, then the error
        return f"{lines[0]} / {lines[-1]}"
    return lines[0]


def try_case(case: Case, base: Path, work: Path, unprivileged: int | None) -> dict:
    tmp = Path(tempfile.mkdtemp(dir=work))
    os.chmod(tmp, 0o755)
    run = tmp / case.run
    if case.run == "run":
        shutil.copytree(base, run)
    if case.make is not None:
        case.make(run, tmp)
    if case.user:
        if unprivileged is None:
            return {"skipped": "no unprivileged user to run as"}
        if case.out == "RUN/view.html":
            for p in [run, *run.rglob("*")]:
                os.chmod(p, 0o555 if p.is_dir() else 0o444)
    whole = is_whole(run) if run.is_dir() else False
    before = digest(run) if run.is_dir() else {}
    out = Path(fill(case.out, run, tmp)) if case.out else None
    out_before = file_digest(out) if out else None
    argv = [fill(a, run, tmp) for a in case.argv]
    proc = snn_rat(*argv, cwd=tmp, user=unprivileged if case.user else None)
    after = digest(run) if run.is_dir() else {}
    changed = sorted(k for k in before if before[k] != after.get(k))
    out_after = file_digest(out) if out else None
    written = out_after is not None and out_after != out_before
    partial = "--partial" in case.argv
    bad_export = written and not whole and not partial
    says = says_partial(out) if (partial and written and not whole) else ""
    traceback = "Traceback" in proc.stderr
    ok = (not traceback and not bad_export and not changed and proc.returncode == case.expect
          and (case.expect != 0 or whole or says))
    leftovers = [p.name for p in tmp.rglob(".*.tmp*")]
    if case.user and case.out == "RUN/view.html":
        for p in [run, *run.rglob("*")]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
    err = first_line(proc.stderr).replace(str(run), "RUN" if case.run == "run" else case.run)
    err = re.sub(r"\.[A-Za-z0-9_]{8}\.tmp", ".XXXXXXXX.tmp", err.replace(f"{tmp}/", ""))  # mkstemp's random part
    return {"exit": proc.returncode, "stderr": err, "traceback": traceback,
            "bad_export": bad_export, "changed": changed, "says": says, "ok": ok and not leftovers,
            "leftovers": leftovers, "whole": whole}


def nobody() -> int | None:
    """An unprivileged uid to run as, when this process is root and ``setpriv`` exists."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        return None
    try:
        import pwd

        return pwd.getpwnam("nobody").pw_uid
    except KeyError:
        return 65534


def make_run(work: Path) -> Path:
    out = work / "short-run"
    argv = ["run", "associative_learning", "--out", str(out), "--quiet"]
    for s in SHORT:
        argv += ["--set", s]
    proc = snn_rat(*argv, cwd=work, timeout=1800)
    if proc.returncode != 0:
        sys.exit(f"bad_inputs: the short run failed (exit {proc.returncode}):\n{proc.stderr}")
    return out


def md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", help="a short complete run to damage copies of (default: make one, about 15 s)")
    ap.add_argument("--out", help="also write the table to this markdown file, headed by the command and commit")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="snn-rat-bad-inputs-"))
    os.chmod(work, 0o755)
    try:
        base = Path(args.run).resolve() if args.run else make_run(work)
        if not is_whole(base):
            sys.exit(f"bad_inputs: {base} is not a whole run")
        user = nobody()
        rows, failed, tracebacks, exported, changed = [], 0, 0, 0, 0
        for i, case in enumerate(cases(), 1):
            r = try_case(case, base, work, user)
            cmd = "snn-rat " + " ".join(shown(a) for a in case.argv)
            if "skipped" in r:
                rows.append(f"| {i} | {md(case.name)} | `{md(cmd)}` | - | skipped: {r['skipped']} | | | | |")
                continue
            failed += not r["ok"]
            tracebacks += r["traceback"]
            exported += r["bad_export"]
            changed += bool(r["changed"])
            verdict = "ok" if r["ok"] else "FAIL" + (f" (left {', '.join(r['leftovers'])})" if r["leftovers"] else "")
            rows.append(f"| {i} | {md(case.name)} | `{md(cmd)}` | {r['exit']} | {md(r['stderr'])} | "
                        f"{'yes' if r['traceback'] else 'no'} | {'yes' if r['bad_export'] else 'no'} | "
                        f"{', '.join(r['changed']) or 'no'} | {r['says'] or '-'} | {verdict} |")
        head = ("| # | case | command | exit | stderr, first line | traceback | not-whole run exported without "
                "--partial | run files changed | --partial output says | verdict |\n"
                "|---|---|---|---|---|---|---|---|---|---|")
        n = len(rows)
        skipped = sum("skipped:" in r for r in rows)
        tally = (f"{n} commands ({skipped} skipped): {tracebacks} tracebacks, {exported} exports of a run that is "
                 f"not whole without --partial, {changed} with a file of the run changed; {failed} failing.")
        table = "\n".join([head, *rows])
        print(table)
        print()
        print(tally)
        if args.out:
            commit = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                                    text=True).stdout.strip() or "unknown"
            cmdline = "python benchmarks/bad_inputs.py" + (f" --out {args.out}" if args.out else "")
            Path(args.out).write_text(
                "# Bad inputs to the exports and the viewer\n\n"
                f"Written by `{cmdline}` at commit `{commit}` (regenerate it with the same command). Each row is "
                "one command in its own process, against a copy of one short real run (20 s of training, 10 s each "
                "of test and control) damaged as the case says; `RUN` is the copy, `out` a path beside it. A run "
                "that is not whole is refused (exit 2) unless `--partial`; with it the output says which phases it "
                "holds. 'run files changed' lists every file of the run whose bytes differ after the command.\n\n"
                f"{table}\n\n{tally}\n", encoding="utf-8")
        return 1 if failed else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
