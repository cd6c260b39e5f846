"""A damaged run is never exported as a whole one, and no command writes over the run it
reads: the export and view commands on runs lacking a file, with --partial, on outputs that
cannot be written or are the run's own files (``benchmarks/bad_inputs.py`` tries more)."""

import hashlib
import json
import shutil

import pytest

from snn_rat.cli import main
from snn_rat.results.store import load_run

pynwb = pytest.importorskip("pynwb")
pytest.importorskip("mcap_ros2")
pytest.importorskip("bokeh")

COMMANDS = {"nwb": ["export", "nwb"], "mcap": ["export", "mcap"], "view": ["view"], "nir": ["export", "nir", "--run"]}
SUFFIX = {"nwb": ".nwb", "mcap": ".mcap", "view": ".html", "nir": ".nir"}


def digest(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def copy(export_run, tmp_path):
    """A fresh copy of the short export run, to damage."""
    def make(name="run"):
        return shutil.copytree(export_run.path, tmp_path / name)
    return make


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("fmt", sorted(COMMANDS))
def test_an_output_whose_parent_is_a_file_is_one_clean_line(fmt, export_run, tmp_path, capsys):
    (tmp_path / "afile").write_text("a file")
    out = tmp_path / "afile" / "sub" / f"run{SUFFIX[fmt]}"
    before = digest(export_run.path)
    assert main(COMMANDS[fmt] + [str(export_run.path), "-o", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert str(out) in line and "afile is not a folder" in line
    assert (tmp_path / "afile").read_text() == "a file" and digest(export_run.path) == before


@pytest.mark.parametrize("damage, named", [
    (lambda run: (run / "phase_control.npz").unlink(), "phase_control.npz missing"),
    (lambda run: (run / "summary.json").unlink(), "summary.json missing"),
    (lambda run: (run / "run.json").write_text(json.dumps({**json.loads((run / "run.json").read_text()),
                                                            "status": "running"})), "run.json says 'running'"),
], ids=["phase", "summary", "running"])
def test_a_run_that_is_not_whole_is_refused_naming_what_is_missing(damage, named, copy, tmp_path, capsys):
    run = copy()
    damage(run)
    loaded = load_run(run)
    assert not loaded.complete and loaded.missing() == [named]
    before = digest(run)
    for fmt, cmd in COMMANDS.items():
        out = tmp_path / f"out{SUFFIX[fmt]}"
        assert main(cmd + [str(run), "-o", str(out)]) == 2, fmt
        line = one_error_line(capsys.readouterr().err)
        assert named in line and "not a whole run" in line and "--partial" in line, line
        assert not out.exists()
    assert main(["view", str(run)]) == 2  # the default output, RUN/view.html
    assert named in capsys.readouterr().err
    assert digest(run) == before and not (run / "view.html").exists()


def test_load_run_is_complete_only_with_every_phase_its_config_names(export_run, copy):
    assert export_run.complete and load_run(export_run.path).missing() == []
    run = copy()
    (run / "phase_test.npz").unlink()
    loaded = load_run(run)
    assert loaded.status == "complete" and not loaded.complete
    assert loaded.phases == ["training", "control"] and loaded.named_phases == ["training", "test", "control"]


@pytest.fixture
def no_control(copy):
    run = copy()
    (run / "phase_control.npz").unlink()
    return run


def test_partial_nwb_says_which_phases_it_holds(no_control, tmp_path, capsys):
    out = tmp_path / "partial.nwb"
    assert main(["export", "nwb", str(no_control), "-o", str(out), "--partial"]) == 0
    assert "PARTIAL RUN: holds phases training, test" in capsys.readouterr().err
    with pynwb.NWBHDF5IO(str(out), mode="r") as io:
        nwb = io.read()
        assert ("PARTIAL RUN: holds phases training, test (its config names training, test, control); "
                "not whole: phase_control.npz missing.") in nwb.session_description
        epochs = nwb.epochs.to_dataframe()
        assert list(epochs["phase"]) == ["training", "test"] and not epochs["run_complete"].any()


def test_a_whole_runs_nwb_epochs_say_it_is_whole(export_run, tmp_path):
    from snn_rat.export.nwb import write

    with pynwb.NWBHDF5IO(str(write(export_run, tmp_path / "whole.nwb")), mode="r") as io:
        nwb = io.read()
        assert nwb.epochs.to_dataframe()["run_complete"].all() and "PARTIAL" not in nwb.session_description


def test_partial_mcap_holds_a_metadata_record_of_its_phases(no_control, export_run, tmp_path):
    from mcap.reader import make_reader

    out = tmp_path / "partial.mcap"
    assert main(["export", "mcap", str(no_control), "-o", str(out), "--partial"]) == 0
    with open(out, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["partial_run"]["phases"] == "training,test"
    assert meta["partial_run"]["phases_named"] == "training,test,control"
    assert meta["partial_run"]["missing"] == "phase_control.npz missing"
    assert meta["snn_rat"]["phases"] == "training,test"
    whole = tmp_path / "whole.mcap"
    assert main(["export", "mcap", str(export_run.path), "-o", str(whole)]) == 0
    with open(whole, "rb") as fh:
        assert "partial_run" not in {m.name for m in make_reader(fh).iter_metadata()}


def test_partial_page_says_it_in_its_title(no_control, tmp_path):
    import re

    out = tmp_path / "partial.html"
    assert main(["view", str(no_control), "-o", str(out), "--partial"]) == 0
    title = re.search(r"<title>([^<]*)</title>", out.read_text(encoding="utf-8")).group(1)
    assert "PARTIAL RUN: holds phases training, test (its config names training, test, control)" in title


@pytest.mark.parametrize("fmt, target", [("view", "summary.json"), ("mcap", "phase_test.npz"), ("nwb", "run.json"),
                                         ("nir", "config.json"), ("view", "figures/weight.png"),
                                         ("nwb", "new.npz")])
def test_no_command_writes_over_a_file_of_the_run_it_reads(fmt, target, copy, capsys):
    run = copy()
    (run / "figures").mkdir(exist_ok=True)
    (run / "figures" / "weight.png").write_bytes(b"png")
    before = digest(run)
    assert main(COMMANDS[fmt] + [str(run), "-o", str(run / target), "--force"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "is a file of the run" in line and target in line
    assert digest(run) == before and load_run(run).complete


def test_a_link_to_a_file_of_the_run_is_refused(copy, tmp_path, capsys):
    run = copy()
    link = tmp_path / "page.html"
    link.symlink_to(run / "summary.json")
    before = digest(run)
    assert main(["view", str(run), "-o", str(link), "--force"]) == 2
    assert "is a file of the run" in capsys.readouterr().err and digest(run) == before


@pytest.mark.parametrize("argv, usage", [
    (["export", "nwb", "RUN", "-o", "x.nwb", "--bogus"], "usage: snn-rat export nwb "),
    (["export", "mcap", "RUN", "-o", "x.mcap", "--bogus"], "usage: snn-rat export mcap "),
    (["view", "RUN", "--bogus"], "usage: snn-rat view "),
    (["export", "nir", "--bogus", "-o", "x.nir"], "usage: snn-rat export nir "),
])
def test_an_unknown_option_after_a_subcommand_prints_its_usage(argv, usage, export_run, tmp_path, capsys,
                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main([str(export_run.path) if a == "RUN" else a for a in argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(usage) and "unrecognized arguments: --bogus" in err
    assert not list(tmp_path.iterdir())
