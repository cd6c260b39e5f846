"""``snn-rat report SWEEP_DIR -o FILE.md`` (snn_rat.sweeps.markdown): a real sweep folder
as a Markdown result file, headed by the commands and the commit, holding sweep.json's
numbers; an unfinished sweep, a folder that is not a sweep and an existing file refused."""

import json
import shlex
import shutil

import pytest

from snn_rat import __version__
from snn_rat.cli import build_parser, main
from snn_rat.sweeps import SweepInterrupted, parse_seeds, parse_vary, plan, sweep

EXPERIMENT = "associative_learning"
SETS = ("phases.training.duration_s=2", "phases.test.duration_s=1", "phases.control.duration_s=1")
RESAMPLES = 200


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """A finished sweep of two seeds, and a copy of it without seed 1's run, finished by the
    same command stopped (as by Ctrl-C) before its run came back: the sweep's own code
    writes its results.csv and sweep.json, with the run to do missing."""
    import signal

    from snn_rat.sweeps import orchestrate
    from snn_rat.sweeps.execute import Stopped

    root = tmp_path_factory.mktemp("report")
    done, stopped = root / "done", root / "stopped"
    sweep(EXPERIMENT, [0, 1], {}, SETS, done, workers=1, figures=False, resamples=RESAMPLES)
    shutil.copytree(done, stopped, ignore=shutil.ignore_patterns("seed-1"))

    def stopped_at_once(todo, *args):
        assert [s.seed for s in todo] == [1]
        raise Stopped(signal.SIGINT, 0)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(orchestrate, "execute", stopped_at_once)
        with pytest.raises(SweepInterrupted):
            sweep(EXPERIMENT, [0, 1], {}, SETS, stopped, figures=False, resamples=RESAMPLES)
    return done, stopped


def _report(capsys, *argv):
    code = main(["report", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def _expected_command(folder):
    return f"snn-rat sweep {EXPERIMENT} --seeds 0-1 " + " ".join(f"--set {s}" for s in SETS) + f" --out {folder}"


def _sweep_command(text):
    lines = [ln for ln in text.splitlines() if ln.startswith("Sweep: `")]
    assert len(lines) == 1, text[:800]
    return lines[0].split("`")[1]


def test_the_head_names_the_sweep_command_the_commit_and_the_report_command(sweeps, tmp_path, capsys):
    done, _ = sweeps
    out = tmp_path / "result.md"
    code, said, _ = _report(capsys, done, "-o", out)
    assert code == 0 and f"wrote {out}: 1 point, 2 of 2 runs" in said
    text = out.read_text()
    assert text.startswith(f"# Sweep of {EXPERIMENT}, seeds 0-1\n")
    command = _sweep_command(text)
    assert command == _expected_command(done)
    # the command plans exactly the runs in the folder: same folders, same config hashes
    args = build_parser().parse_args(shlex.split(command)[1:])
    _, specs, _, _ = plan(args.experiment, parse_seeds(args.seeds), parse_vary(args.vary), args.set, args.out)
    assert len(specs) == 2
    for spec in specs:
        assert json.loads((done / "runs" / "base" / f"seed-{spec.seed}" / "run.json").read_text())[
            "config_hash"] == spec.config_hash
    # the runs keep the package's commit when it runs from a git checkout of its own (an
    # installed package has none, and the file says so, with the version the runs keep)
    from snn_rat.core.provenance import package_commit

    at = package_commit()
    if at is None:
        assert "Runs made at: commit not recorded" in text and f"package version `{__version__}`" in text
    else:
        assert f"Runs made at commit `{at}`." in text
    assert f"Written by `snn-rat report {done} -o {out}`" in text
    assert "partial" not in text


def test_the_tables_hold_the_statistics_of_sweep_json(sweeps, tmp_path, capsys):
    done, _ = sweeps
    out = tmp_path / "result.md"
    assert _report(capsys, done, "-o", out)[0] == 0
    lines = out.read_text().splitlines()
    info = json.loads((done / "sweep.json").read_text())
    (point,) = info["points"]
    assert f"## {point['label']}" in lines and "2 complete runs, seeds 0-1." in lines
    shown = [k for k in info["headline"] if k in point["outcomes"]]
    assert len(shown) >= 8
    for k in shown:
        o = point["outcomes"][k]
        assert o["n"] == 2
        row = f"| `{k}` | 2 | {o['median']:.4g} | {o['mean']:.4g} | [{o['ci_low']:.4g}, {o['ci_high']:.4g}] |"
        assert row in lines, row
    paired = point["paired"]["test-control"]
    names = [k[len("phases.test."):] for k in shown if k.startswith("phases.test.")]
    assert "red_zone_entries" in names
    for name in names:
        o = paired[name]
        p = "-" if o["wilcoxon_p"] != o["wilcoxon_p"] else f"{o['wilcoxon_p']:.4g}"
        row = (f"| test - control | `{name}` | {o['n']} | {o['median_difference']:.4g} | "
               f"[{o['ci_low']:.4g}, {o['ci_high']:.4g}] | {p} |")
        assert row in lines, row


def test_an_existing_file_is_replaced_only_with_force(sweeps, tmp_path, capsys):
    done, _ = sweeps
    out = tmp_path / "result.md"
    out.write_text("kept\n")
    code, _, err = _report(capsys, done, "-o", out)
    assert code == 2 and f"{out} exists; use --force" in err
    assert out.read_text() == "kept\n"
    code, _, _ = _report(capsys, done, "-o", out, "--force")
    assert code == 0 and out.read_text().startswith("# Sweep of")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.md"]   # no temporary file left
    code, _, err = _report(capsys, done, "-o", done / "sweep.json", "--force")
    assert code == 2 and "file of the sweep" in err


def test_an_unfinished_sweep_is_refused_unless_partial(sweeps, tmp_path, capsys):
    done, stopped = sweeps
    info = json.loads((stopped / "sweep.json").read_text())
    assert (info["runs"], info["runs_complete"]) == (2, 1)
    out = tmp_path / "result.md"
    code, _, err = _report(capsys, stopped, "-o", out)
    assert code == 2 and f"{stopped}: incomplete sweep: 1 of 2 runs not complete (1 missing)" in err
    assert "--partial" in err and not out.exists()
    code, said, err = _report(capsys, stopped, "-o", out, "--partial")
    assert code == 0 and "1 point, 1 of 2 runs" in said and "partial" in err
    text = out.read_text()
    lines = text.splitlines()
    assert lines[2].startswith("**partial: 1 of 2 runs**")
    assert _sweep_command(text) == _expected_command(stopped)
    assert f"Written by `snn-rat report {stopped} -o {out} --partial`" in text
    assert "1 complete run, seeds 0." in lines
    assert any(ln.startswith("| `phases.test.red_zone_entries` | 1 |") for ln in lines)


def test_a_folder_that_is_not_a_whole_sweep_is_refused_naming_the_file_and_key(sweeps, tmp_path, capsys):
    done, _ = sweeps
    out = tmp_path / "result.md"
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = _report(capsys, empty, "-o", out)
    assert code == 2 and f"{empty}: not a sweep folder" in err
    code, _, err = _report(capsys, tmp_path / "nowhere", "-o", out)
    assert code == 2 and "nowhere: no such folder" in err

    copy = tmp_path / "copy"
    shutil.copytree(done, copy, ignore=shutil.ignore_patterns("runs"))
    info = json.loads((copy / "sweep.json").read_text())
    del info["points"][0]["outcomes"]
    (copy / "sweep.json").write_text(json.dumps(info))
    code, _, err = _report(capsys, copy, "-o", out)
    assert code == 2 and f"{copy / 'sweep.json'}: points[0]: no 'outcomes' key" in err

    (copy / "results.csv").unlink()
    shutil.copy(done / "sweep.json", copy / "sweep.json")
    code, _, err = _report(capsys, copy, "-o", out)
    assert code == 2 and f"{copy / 'results.csv'}: missing" in err
    assert not out.exists()


def test_a_commit_the_run_folders_keep_heads_the_file_and_a_stale_sweep_json_is_refused(sweeps, tmp_path, capsys):
    done, stopped = sweeps
    copy = tmp_path / "copy"
    shutil.copytree(done, copy)
    for seed, where in ((0, "commit"), (1, "provenance")):
        f = copy / "runs" / "base" / f"seed-{seed}" / "run.json"
        info = json.loads(f.read_text())
        info.pop("commit", None)                   # the one the run keeps, replaced by the test's
        info.update({"commit": "abc1234"} if where == "commit" else {"provenance": {"git": {"commit": "abc1234"}}})
        f.write_text(json.dumps(info))
    out = tmp_path / "result.md"
    assert _report(capsys, copy, "-o", out)[0] == 0
    assert "Runs made at commit `abc1234`." in out.read_text()

    shutil.copy(stopped / "results.csv", copy / "results.csv")   # says 1 of 2 where sweep.json says 2 of 2
    code, _, err = _report(capsys, copy, "-o", out, "--force")
    assert code == 2 and f"{copy}: sweep.json counts 2 of 2 runs complete, results.csv 1 of 2" in err


def test_a_sweep_made_from_another_checkout_names_the_bundled_experiment(tmp_path, monkeypatch):
    """``sweep.json`` keeps the experiment's absolute path; a file outside the current
    folder that is byte for byte a bundled experiment is named as the bundled one (not by
    another machine's or checkout's path), and one that differs keeps its path."""
    from snn_rat.core.resources import data_dir
    from snn_rat.sweeps.markdown import experiment_text

    bundled = data_dir("experiments") / "conditioning_blocking.toml"
    elsewhere = tmp_path / "checkout" / "experiments" / bundled.name
    elsewhere.parent.mkdir(parents=True)
    elsewhere.write_bytes(bundled.read_bytes())
    monkeypatch.chdir(bundled.parents[1])
    assert experiment_text(str(elsewhere)) == "experiments/conditioning_blocking.toml"
    monkeypatch.chdir(tmp_path)
    assert experiment_text(str(elsewhere)) == "checkout/experiments/conditioning_blocking.toml"   # under the folder
    (tmp_path / "other").mkdir()
    monkeypatch.chdir(tmp_path / "other")                    # neither file under it: the bundled name
    assert experiment_text(str(elsewhere)) == "conditioning_blocking"
    elsewhere.write_text(bundled.read_text() + "\n# changed\n")
    assert experiment_text(str(elsewhere)) == str(elsewhere)
