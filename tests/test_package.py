"""Packaging: bundled data files are found, and each heavy dependency has one home."""

import ast
from pathlib import Path

import pytest

import snn_rat
from snn_rat.core.resources import data_dir, resolve

PKG = Path(snn_rat.__file__).resolve().parent


def test_bundled_data_folders_are_found():
    assert resolve("open_field", "sim/arenas").name == "open_field.toml"
    assert resolve("rat_bot", "sim/robots").is_file()
    assert (data_dir("sim") / "robots" / "rat_bot.urdf").is_file()
    for folder in ("circuits", "experiments"):
        assert data_dir(folder).is_dir()


def test_installed_package_carries_its_data():
    """Outside a source checkout the data must sit inside the package (``snn_rat/_data``)."""
    in_checkout = (PKG.parent / "pyproject.toml").is_file()
    if in_checkout:
        pytest.skip("running from a source checkout or editable install; .ci/run tests the wheel")
    assert data_dir("sim") == PKG / "_data" / "sim"


# module (path under snn_rat/) allowed to import each heavy dependency
HOMES = {
    "brian2": ("backends/brian2.py",),
    "pybullet": ("worlds/pybullet/",),
    "pybullet_utils": ("worlds/pybullet/",),
    "cv2": ("perception/color.py",),
    "matplotlib": ("plots/",),
    "nir": ("export/nir.py", "backends/snntorch_replay.py", "backends/fixed_point/nir_circuit.py",
            "backends/neurobench_bridge.py"),
    # the NeuroBench bridge runs in its side environment (as lava_bridge.py runs in Lava's)
    "torch": ("backends/snntorch_replay.py", "backends/nir_importers.py", "backends/neurobench_bridge.py"),
    "snntorch": ("backends/snntorch_replay.py", "backends/nir_importers.py"),
    "norse": ("backends/nir_importers.py",),
    "nirtorch": ("backends/nir_importers.py",),
    "lava": ("backends/lava_bridge.py",),
    "dask": ("sweeps/execute.py",),
    "distributed": ("sweeps/execute.py",),
    "scipy": ("analysis/stats.py",),
    "pynwb": ("export/nwb.py",),
    "hdmf": ("export/nwb.py",),
    "mcap": ("export/mcap.py",),
    "mcap_ros2": ("export/mcap.py", "export/cdr.py"),
    "websockets": ("export/live_server.py",),
    "foxglove": ("export/live_layout.py",),
    "mujoco": ("worlds/mujoco/",),
    "bokeh": ("export/viewer.py",),
    "tqdm": ("progress.py",),
    "threadpoolctl": ("core/machine.py",),
}


def imported_modules(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module.split(".")[0]


def test_heavy_dependencies_have_one_home():
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG).as_posix()
        for mod in imported_modules(path):
            if mod in HOMES and not any(rel.startswith(h) for h in HOMES[mod]):
                bad.append(f"{rel} imports {mod}")
    assert not bad, bad


def test_package_import_is_light():
    import subprocess
    import sys

    code = ("import sys, snn_rat, snn_rat.cli, snn_rat.core.config, snn_rat.worlds, snn_rat.worlds.spec, "
            "snn_rat.tasks, snn_rat.experiment, snn_rat.results, snn_rat.model.circuit, snn_rat.interface.bindings; "
            "print(sorted(m for m in ('brian2','pybullet','cv2','matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
