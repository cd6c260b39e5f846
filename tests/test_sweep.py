"""Sweeps (snn_rat.sweeps): the grid, the results, and the faults a sweep must survive: a
worker killed mid-run, Ctrl-C, a rerun, a folder holding other runs."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from snn_rat.core.config import ConfigError
from snn_rat.results import store
from snn_rat.sweeps import SweepError, flatten, grid, parse_vary, sweep

SHORT = ["--set", "phases.training.duration_s=6", "--set", "phases.test.duration_s=3",
         "--set", "phases.control.duration_s=3", "--set", "parallel=false"]


def test_the_grid_is_every_combination_named_by_its_values():
    vary = parse_vary(["circuit.plastic[0].eta=1e-4,3e-4", "behaviour.turn_std_rad_s=0.8,0.6,0.4"])
    pts = grid(vary)
    assert len(pts) == 6 and pts[0].values == {"circuit.plastic[0].eta": "1e-4", "behaviour.turn_std_rad_s": "0.8"}
    assert pts[5].label == "eta=3e-4,turn_std_rad_s=0.4"
    assert pts[1].overrides == ("circuit.plastic[0].eta=1e-4", "behaviour.turn_std_rad_s=0.6")
    assert grid({})[0].label == "base"
    for bad, word in (["eta"], "KEY=V1"), (["a=1", "a=2"], "twice"), (["a=1,1"], "repeats"):
        with pytest.raises(ConfigError, match=word):
            parse_vary(bad)


def test_summaries_flatten_to_dotted_scalars():
    assert flatten({"a": {"b": 1, "c": [2.5, 3]}, "ok": True, "none": None, "s": "x"}) == \
        {"a.b": 1, "a.c.0": 2.5, "a.c.1": 3, "ok": 1}


def test_a_complete_run_of_another_config_is_never_overwritten(tmp_path):
    out = tmp_path / "sw"
    folder = out / "runs" / "base" / "seed-0"
    store.create_run_dir(folder, "closed_loop", 0, {"experiment": {}}, config_hash="another")
    store.mark(folder, "complete")
    store.write_json(folder / "summary.json", {"mine": 1})
    (out / ".snn-rat-sweep").write_text("")
    before = {p: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(SweepError, match="another config"):
        sweep("associative_learning", [0], {}, ("phases.training.duration_s=6",), out)
    assert {p: p.read_bytes() for p in folder.iterdir()} == before


def _cli(out, *extra, workers=1):
    return [sys.executable, "-m", "snn_rat", "sweep", "--seeds", "0-1", *SHORT, "--out", str(out),
            "--workers", str(workers), *extra]


def _statuses(out):
    found = {}
    for f in Path(out, "runs").glob("*/seed-*/run.json"):
        try:
            found[f.parent] = json.loads(f.read_text())["status"]
        except (OSError, ValueError, KeyError):
            pass
    return found


def _wait(pred, timeout=120.0, proc=None):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.1)
    return False


def _results(out):
    with open(Path(out) / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_killed_worker_does_not_lose_a_run(tmp_path):
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "sw"
    proc = subprocess.Popen(_cli(out, "--vary", "behaviour.turn_std_rad_s=0.8,0.6", workers=2),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert _wait(lambda: list(_statuses(out).values()).count("running") == 2, proc=proc), \
            "two runs never ran at once"
        workers = [c for c in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(c.cmdline())]
        assert len(workers) == 2
        killed_while = [f for f, st in _statuses(out).items() if st == "running"]
        workers[0].send_signal(signal.SIGKILL)
        text, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, text
    st = _statuses(out)
    assert len(st) == 4 and set(st.values()) == {"complete"}, st
    for f in killed_while:
        assert store.load_run(f).complete and len(store.load_run(f).phases) == 3
    rows = _results(out)
    assert [(r["label"], r["seed"], r["status"]) for r in rows] == [
        ("turn_std_rad_s=0.8", "0", "complete"), ("turn_std_rad_s=0.8", "1", "complete"),
        ("turn_std_rad_s=0.6", "0", "complete"), ("turn_std_rad_s=0.6", "1", "complete")]
    assert rows[0]["behaviour.turn_std_rad_s"] == "0.8"
    js = json.loads((out / "sweep.json").read_text())
    assert [p["runs_complete"] for p in js["points"]] == [2, 2]
    assert js["points"][0]["outcomes"]["phases.training.weight_end"]["n"] == 2
    assert "red_zone_entries" in js["points"][0]["paired"]["test-control"]
    for name in ("acquisition", "outcomes"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000


def test_ctrl_c_keeps_finished_runs_and_the_same_command_finishes_the_sweep(tmp_path):
    out = tmp_path / "sw"
    proc = subprocess.Popen(_cli(out), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert _wait(lambda: "complete" in _statuses(out).values(), proc=proc), "no run finished"
        proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, text
    assert "stopped by SIGINT" in text and "run the same command again" in text
    done = [f for f, s in _statuses(out).items() if s == "complete"]
    rows = {(r["seed"], r["status"]) for r in _results(out)}
    for f in done:
        assert store.load_run(f).complete
        assert (f.name.split("-")[1], "complete") in rows
    # the same command again: runs what is missing, keeps what is complete
    kept = {f: (f / "phase_training.npz").stat().st_mtime_ns for f in done}
    again = subprocess.run(_cli(out, "--quiet"), capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"{2 - len(done)} simulated now" in again.stdout
    assert {f: (f / "phase_training.npz").stat().st_mtime_ns for f in done} == kept
    assert [r["status"] for r in _results(out)] == ["complete", "complete"]
    # and once more: nothing to simulate
    third = subprocess.run(_cli(out), capture_output=True, text=True, timeout=120)
    assert third.returncode == 0 and "0 simulated now" in third.stdout
    assert "2 complete, 0 to run" in third.stderr


def test_a_second_sweep_on_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "sw"
    out.mkdir()
    (out / ".snn-rat-sweep").write_text("")
    import fcntl

    with open(out / ".sweep.lock", "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        with pytest.raises(SweepError, match="another sweep"):
            sweep("associative_learning", [0], {}, ("phases.training.duration_s=6",), out)
    assert sorted(p.name for p in out.iterdir()) == [".snn-rat-sweep", ".sweep.lock"]
