"""The export and view commands on bad input, progress lines, and a run without raw sensors."""

import io
import shutil

import numpy as np
import pytest

from snn_rat.cli import main

pytest.importorskip("pynwb")
pytest.importorskip("mcap_ros2")
pytest.importorskip("bokeh")

COMMANDS = (["export", "nwb"], ["export", "mcap"], ["view"])


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c[-1])
def test_bad_runs_and_existing_files_exit_2_and_leave_files_alone(cmd, export_run, tmp_path, capsys):
    out = tmp_path / "out.bin"
    assert main(cmd + [str(tmp_path / "nowhere"), "-o", str(out)]) == 2
    assert "nowhere" in capsys.readouterr().err and not out.exists()

    out.write_bytes(b"keep me")
    assert main(cmd + [str(export_run.path), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_bytes() == b"keep me"

    empty = tmp_path / "empty"  # a run that stopped before its first phase
    empty.mkdir()
    for name in ("run.json", "config.json"):
        shutil.copy(export_run.path / name, empty / name)
    target = tmp_path / "new.out"
    assert main(cmd + [str(empty), "-o", str(target)]) == 2
    assert "no closed-loop phase" in capsys.readouterr().err and not target.exists()

    corrupt = tmp_path / "corrupt"
    shutil.copytree(export_run.path, corrupt)
    (corrupt / "phase_test.npz").write_bytes(b"not a zip file")
    assert main(cmd + [str(corrupt), "-o", str(target)]) == 2
    assert "phase_test.npz" in capsys.readouterr().err and not target.exists()
    assert not list(tmp_path.glob(".*.tmp*")), "no temporary file is left behind"


def test_force_replaces_and_the_commands_report(export_run, tmp_path, capsys):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"old")
    assert main(["export", "mcap", str(export_run.path), "-o", str(out), "--force"]) == 0
    text = capsys.readouterr().out
    assert "/scan: 320" in text and out.read_bytes()[:5] == b"\x89MCAP"
    assert main(["view", str(export_run.path), "-o", str(tmp_path / "v.html")]) == 0
    assert "MB" in capsys.readouterr().out


def test_progress_lines_every_10_percent_when_not_a_terminal():
    from snn_rat.progress import Progress

    buf = io.StringIO()
    p = Progress(stream=buf)
    assert not p.tty
    for phase, dur in (("training", 360.0), ("test", 180.0)):
        for k in range(1, int(dur) + 1):
            p(phase, float(k), dur, k / 8.0)
    p.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 20 and "\r" not in buf.getvalue()
    assert lines[0].split() == ["training", "10%", "36/360", "s", "robot,", "8.0x", "real", "time,", "0:40", "left"]
    assert lines[-1].startswith("  test") and "100%" in lines[-1] and "0:00 left" in lines[-1]


def test_progress_bar_on_a_terminal():
    from snn_rat.progress import Progress

    buf = io.StringIO()
    p = Progress(stream=buf, tty=True)
    for k in range(1, 61):
        p("training", float(k), 60.0, k / 4.0)
    text = buf.getvalue()
    assert "\r" in text and "100%" in text and "4.0x real time" in text and "training" in text


def test_a_run_without_raw_sensors_exports_what_it_has(tmp_path):
    from snn_rat.experiment import run_experiment
    from snn_rat.export.mcap import write

    run = run_experiment("associative_learning", out=tmp_path / "run", seed=0, figures=False,
                         overrides=("record_sensors=false", "phases.training.duration_s=2",
                                    "phases.test.duration_s=1", "phases.control.duration_s=1"))
    assert "lidar_ranges" not in run.phase("training") and "lidar_ranges" not in run.schema["streams"]
    counts = write(run, tmp_path / "run.mcap")
    assert "/scan" not in counts and counts["/tf"] == 80


def test_raw_sensors_are_kept_at_their_rates(export_run):
    from snn_rat.export.common import jpeg_frames
    from snn_rat.perception.color import decode_jpeg

    view = export_run.phase("training")
    assert len(view["lidar_t"]) == 240 and view["lidar_ranges"].shape == (240, 271)
    assert np.allclose(np.diff(view["lidar_t"]), 0.1)
    frames = jpeg_frames(view)
    assert len(frames) == len(view["camera_t"]) == 240
    assert decode_jpeg(frames[10]).shape == (48, 64, 3)
    assert view["imu_accel"].shape == (len(view["imu_t"]), 3) == view["imu_gyro"].shape
    # a robot on the floor feels about g along its z axis
    assert np.median(view["imu_accel"][:, 2]) == pytest.approx(9.81, abs=0.5)
    assert export_run.unit("lidar_ranges") == "m"
