"""A run as a Neurodata Without Borders file (``snn-rat export nwb RUN -o run.nwb``).

What goes where (one time base for the whole run: seconds of robot time from the start of
the first phase, :mod:`snn_rat.export.common`):

- ``units``: one unit per neuron, in the circuit's order, with columns ``neuron``
  (its name: ``grid_0``, ``motion``, ...) and ``population``; ``spike_times`` in s;
  the neural time step as ``resolution``.
- ``epochs``: one interval per phase, tagged with its name, with the phase's props,
  plasticity, start weights, whether it ran to its end and whether the run it comes
  from is whole (``run_complete``; false in a ``--partial`` export, whose session
  description names the phases it holds and what the run lacks).
- ``processing/behavior``: ``Position`` with three ``SpatialSeries`` (x, y in m, arena
  frame): ``true_pose`` (the simulator's ground truth), ``estimated_pose`` (what the grid
  neurons read) and ``odometry``; ``CompassDirection`` with the three headings (rad);
  ``behaviour_mode`` (codes in its description); the ``avoidances`` intervals (from each
  onset to the end of the manoeuvre) with their cause, when the run has any.
- ``acquisition``: ``imu_vibration`` (m/s^2, every IMU sample, 200 Hz by default).
- ``processing/perception``: ``<colour>_fraction`` (fraction of the camera frame, per tick).
- ``processing/plasticity``: one ``weight_<pre>_to_<post>`` per plastic synapse (the jump
  of the post-synaptic potential, dimensionless, per tick).
- ``general``: the resolved config as JSON in ``protocol``; the subject is the simulated
  robot (species: the rat it stands in for).

The format needs a session start time; a run's data have none (every time is robot
time), so it is :data:`SESSION_START`, a fixed date, and the file's creation date is the
same: with the object ids derived from the run (:func:`_fix_object_ids`), the same run
gives the same bytes.  Open the file with ``pynwb.NWBHDF5IO(path).read()``, NWB Widgets
or Neurosift (``docs/EXPORT.md``).
"""

from __future__ import annotations

import hashlib
import uuid
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from hdmf.backends.hdf5.h5_utils import H5DataIO
from pynwb import NWBHDF5IO, NWBFile, TimeSeries
from pynwb.behavior import CompassDirection, Position, SpatialSeries
from pynwb.epoch import TimeIntervals
from pynwb.file import Subject
from pynwb.misc import Units

from .. import __version__
from ..results.store import Run
from .common import (atomic_path, check_output, colors, config_json, partial_note, period_s, plastic_labels, population,
                     require_phases, require_whole)

SESSION_START = datetime(2000, 1, 1, tzinfo=timezone.utc)  # a fixed origin, not a wall-clock time
ARENA_FRAME = ("arena frame: origin at the centre of the arena floor, x towards the centre of the red arc "
               "(0 deg), y 90 deg counter-clockwise from x, z up; metres")
MODE_CODES = "0 explore, 1 back up, 2 turn away, 3 escape, 4 orient (look for landmarks)"
AVOIDING = (1, 2, 3)  # behaviour modes of an avoidance manoeuvre


def _gz(data) -> H5DataIO:
    return H5DataIO(np.asarray(data), compression="gzip", compression_opts=4, shuffle=True)


def _timeline(run: Run, phases: list[str], name: str, column: str | None = None) -> np.ndarray:
    parts = []
    for ph in phases:
        view = run.phase(ph)
        parts.append(view.column(name, column) if column is not None else view.stream(name))
    return np.concatenate(parts)


def build(run: Run) -> NWBFile:
    """The run as an in-memory :class:`pynwb.NWBFile` (see the module's docstring)."""
    phases = require_phases(run)
    offsets = run.phase_offsets()
    period = period_s(run, phases[0])
    rate = 1.0 / period
    note = partial_note(run, phases)
    nwb = _new_file(run, phases, note)
    _units(nwb, run, phases, offsets)
    _epochs(nwb, run, phases, offsets, whole=not note)
    _behaviour(nwb, run, phases, offsets, period, rate)
    _sensors(nwb, run, phases, offsets, rate)
    return nwb


def _new_file(run: Run, phases: list[str], note: str) -> NWBFile:
    """The file with the session's description, identifier, fixed dates, the run's
    configuration as its protocol, and the simulated robot as its subject; ``note``: what a
    partial run lacks."""
    cfg = run.config
    exp = cfg.get("experiment", {})
    seed = run.info.get("seed", cfg.get("seed", 0))
    ident = f"snn-rat/{exp.get('name', run.kind)}/seed-{seed}/{run.info.get('config_hash', 'unhashed')}"
    if note:
        ident += f"/partial-{'-'.join(phases)}"
    return NWBFile(
        session_description=(f"snn-rat run of the experiment '{exp.get('name', run.kind)}' (seed {seed}): "
                             f"{exp.get('description', '')}. A spiking circuit (Brian2) drives a simulated "
                             "differential-drive robot (pybullet) in a circular open field, closed loop; "
                             f"phases {', '.join(phases)}; run status {run.status}." + (f" {note}" if note else "")),
        identifier=ident,
        session_start_time=SESSION_START,
        timestamps_reference_time=SESSION_START,
        file_create_date=[SESSION_START],
        session_id=f"{exp.get('name', run.kind)}-seed-{seed}",
        experiment_description=("Associative learning in a neuromorphic robot: a colour (the conditioned stimulus) "
                                "predicts a bump (IMU vibration, the unconditioned stimulus); the colour-to-motion "
                                "synapse learns by Oja's rule. Simulation, not an animal recording; every time is "
                                "robot (simulated) time from the start of the first phase."),
        keywords=["spiking neural network", "neuromorphic robot", "associative learning", "grid cells",
                  "place cells", "Oja rule", "simulation"],
        protocol=config_json(run),
        notes=(f"Written by snn-rat {__version__} from the run folder {run.path.name}. The session start time "
               f"is a fixed date ({SESSION_START.isoformat()}), not when the run ran: the run's data hold robot time "
               "only. 'protocol' holds the run's resolved configuration (config.json) as JSON."),
        source_script="snn-rat export nwb",
        source_script_file_name="snn_rat/export/nwb.py",
        subject=Subject(
            subject_id=f"{exp.get('robot', 'rat_bot')}-simulated",
            description=("A simulated differential-drive robot (pybullet; URDF "
                         f"{Path(str(cfg.get('urdf', 'rat_bot.urdf'))).name}) with a LiDAR, an RGB camera, an IMU "
                         "and wheel odometry, controlled by a spiking circuit; it stands in for the rat of the "
                         "open-field experiment, so 'species' names the animal modelled, not the subject."),
            species="Rattus norvegicus", sex="O", age="P0D"),
    )


def _behaviour(nwb: NWBFile, run: Run, phases: list[str], offsets: dict, period: float, rate: float) -> None:
    """The ``behavior`` module: the true and estimated pose and the odometry (positions and
    headings), the behaviour mode at every tick and the avoidances."""
    behavior = nwb.create_processing_module("behavior", "Pose of the robot and its behaviour, per control tick")
    pos = Position(name="Position")
    heading = CompassDirection(name="CompassDirection")
    for name, (sx, sy, syaw), what in (
            ("true_pose", ("x", "y", "yaw"), "true position (simulator ground truth; the circuit never sees it)"),
            ("estimated_pose", ("pose_x", "pose_y", "pose_yaw"),
             "estimated position: path integration corrected by the landmarks (what the grid neurons read)"),
            ("odometry", ("odom_x", "odom_y", "odom_yaw"), "odometry: wheels and gyro, dead reckoning")):
        xy = np.stack([_timeline(run, phases, sx), _timeline(run, phases, sy)], axis=1)
        pos.add_spatial_series(SpatialSeries(name=name, data=_gz(xy), reference_frame=ARENA_FRAME, unit="meters",
                                             starting_time=0.0, rate=rate, description=f"{what}; columns x, y"))
        heading.add_spatial_series(SpatialSeries(
            name=f"{name}_heading", data=_gz(_timeline(run, phases, syaw)), unit="radians", starting_time=0.0,
            rate=rate, reference_frame="counter-clockwise from the arena frame's +x axis, in (-pi, pi]",
            description=f"heading of the {name.replace('_', ' ')}"))
    behavior.add(pos)
    behavior.add(heading)
    mode = _timeline(run, phases, "mode")
    behavior.add(TimeSeries(name="behaviour_mode", data=_gz(mode.astype(np.int8)), unit="n.a.", starting_time=0.0,
                            rate=rate, description=f"behaviour mode at each tick: {MODE_CODES}"))
    if any(ev.get("phase") in phases for ev in run.events):
        behavior.add(_avoidances(run, phases, offsets, mode, period))


def _units(nwb: NWBFile, run: Run, phases: list[str], offsets: dict) -> None:
    names = run.phase(phases[0]).names
    circuit = run.config.get("circuit", {})
    dt = circuit.get("dt_s") or run.config.get("experiment", {}).get("dt_s")
    nwb.units = Units(name="units", description="one unit per neuron of the spiking circuit (simulated, Brian2)",
                      resolution=float(dt) if dt else None)
    nwb.add_unit_column("neuron", "the neuron's name in the circuit (the key of spikes, weights and figures)")
    nwb.add_unit_column("population", "the neuron's population (grid, place, vibration, color, motion)")
    trains = {n: [] for n in names}
    for ph in phases:
        view = run.phase(ph)
        if view.names != names:
            raise ValueError(f"{view.path}: neurons {view.names} differ from the first phase's {names}")
        for n, t in view.spike_trains().items():
            trains[n].append(np.asarray(t, dtype=float) + offsets[ph])
    for n in names:
        nwb.add_unit(spike_times=np.concatenate(trains[n]) if trains[n] else np.zeros(0), neuron=n,
                     population=population(n, circuit))


def _epochs(nwb: NWBFile, run: Run, phases: list[str], offsets: dict, whole: bool = True) -> None:
    for col, desc in (("phase", "the phase's name in the experiment file"),
                      ("bumpers", "the road bumpers stand in the arena"),
                      ("vibration_input", "the vibration neuron receives the IMU's vibration"),
                      ("plasticity", "the plastic synapses learn (Oja's rule)"),
                      ("start_weights", "'initial' (the circuit file's) or 'learned' (from the phase that learned)"),
                      ("complete", "the phase ran to its end (false: cut by a stop or a failure)"),
                      ("run_complete", "the run this file comes from is whole: every phase its config names, "
                                       "status complete (false: a partial export; the session description "
                                       "names the phases it holds and what the run lacks)")):
        nwb.add_epoch_column(col, desc)
    for ph in phases:
        pc = run.phase_config(ph)
        view = run.phase(ph)
        start = offsets[ph]
        nwb.add_epoch(start_time=start, stop_time=start + len(view.t) * period_s(run, ph), tags=[ph], phase=ph,
                      bumpers=bool(pc.get("bumpers", True)), vibration_input=bool(pc.get("vibration", True)),
                      plasticity=bool(pc.get("plasticity", False)), start_weights=str(pc.get("weight", "initial")),
                      complete=bool(view.complete), run_complete=whole)


def _avoidances(run: Run, phases: list[str], offsets: dict, mode: np.ndarray, period: float) -> TimeIntervals:
    """Each avoidance from its onset (the event's tick) to the first tick after it that is
    not in an avoidance mode (back up, turn, escape), or the phase's end."""
    table = TimeIntervals(name="avoidances", description=(
        "every avoidance: start at its onset, stop when the robot leaves the avoidance manoeuvre (back up, "
        "turn, escape); cause 'vibration' (a bump) or 'color' (the learned response)"))
    for col, desc in (("cause", "what triggered it: vibration, color or other"), ("phase", "the phase"),
                      ("x", "true x at the onset (m, arena frame)"), ("y", "true y at the onset (m, arena frame)"),
                      ("yaw", "true heading at the onset (rad)"),
                      ("motion_spikes", "spikes of the motion neuron in the tick that triggered it"),
                      ("vibration_peak", "peak IMU vibration of the tick before (m/s^2)")):
        table.add_column(col, desc)
    ends = np.cumsum([len(run.phase(p).t) for p in phases])
    starts = ends - np.array([len(run.phase(p).t) for p in phases])
    for ev in run.events:
        ph = ev.get("phase")
        if ph not in phases:
            continue
        j = phases.index(ph)
        k = starts[j] + int(round(ev["t"] / period))
        stop = k + 1
        while stop < ends[j] and mode[stop] in AVOIDING:
            stop += 1
        table.add_interval(start_time=offsets[ph] + float(ev["t"]), stop_time=float(stop - starts[j]) * period
                           + offsets[ph], cause=str(ev["cause"]), phase=ph, x=float(ev["x"]), y=float(ev["y"]),
                           yaw=float(ev["yaw"]), motion_spikes=int(ev.get("motion_spikes", 0)),
                           vibration_peak=float(ev.get("vibration_peak", 0.0)))
    return table


def _sensors(nwb: NWBFile, run: Run, phases: list[str], offsets: dict, rate: float) -> None:
    imu_t = np.concatenate([run.phase(p)["imu_t"] + offsets[p] for p in phases])
    imu_v = np.concatenate([run.phase(p)["imu_vibration"] for p in phases])
    # regular samples (every phase complete, one after another) by start and rate, as NWB
    # prefers; timestamps otherwise (a phase cut short leaves a gap)
    step = np.diff(imu_t)
    regular = len(imu_t) > 1 and np.allclose(step, step[0], rtol=0, atol=1e-9)
    timing = ({"starting_time": float(imu_t[0]), "rate": 1.0 / float(step[0])} if regular
              else {"timestamps": _gz(imu_t)})
    nwb.add_acquisition(TimeSeries(
        name="imu_vibration", data=_gz(imu_v), unit="m/s^2", **timing,
        description="vibration of every IMU sample, a = sqrt(x^2 + y^2 + (z - g)^2) of the specific force "
                    "(robot frame); the vibration neuron is driven above the binding's threshold"))
    perception = nwb.create_processing_module("perception", "What the camera's colour detection reported, per tick")
    for c in colors(run, phases[0]):
        perception.add(TimeSeries(name=f"{c}_fraction", data=_gz(_timeline(run, phases, f"{c}_fraction")),
                                  unit="n.a.", starting_time=0.0, rate=rate,
                                  description=f"fraction (0-1) of the camera frame's pixels in the colour {c}"))
    labels = plastic_labels(run, phases[0])
    if labels:
        plastic = nwb.create_processing_module("plasticity", "Weights of the plastic synapses, per tick")
        for lab in labels:
            pre, post = lab.split("->")
            plastic.add(TimeSeries(
                name=f"weight_{pre}_to_{post}", data=_gz(_timeline(run, phases, "plastic_weights", lab)),
                unit="n.a.", starting_time=0.0, rate=rate,
                description=f"weight of the plastic synapse {lab}: the jump of the post-synaptic membrane "
                            "potential per pre-synaptic spike, in units of the threshold (dimensionless)"))


def _fix_object_ids(nwb: NWBFile, seed_text: str) -> None:
    """Replace the random (uuid4) object ids of every container by ids derived from the
    run and the container's place in the file, so the same run gives the same bytes."""
    ns = uuid.UUID(bytes=hashlib.sha256(seed_text.encode()).digest()[:16])
    for i, obj in enumerate([nwb] + sorted(nwb.all_children(), key=lambda c: _path(c))):
        if obj is nwb and i:
            continue
        obj._AbstractContainer__object_id = str(uuid.uuid5(ns, f"{i}:{_path(obj)}"))


def _path(obj) -> str:
    parts = []
    while obj is not None:
        parts.append(f"{type(obj).__name__}:{obj.name}")
        obj = obj.parent
    return "/".join(reversed(parts))


def write(run: Run, path: str | Path, force: bool = False, partial: bool = False) -> Path:
    """Write the run as an NWB file at ``path`` (atomically; an existing file only with
    ``force``, a file of the run never).  A run that is not whole (:meth:`Run.missing`)
    only with ``partial``, and the file says so.  Returns the path."""
    path = check_output(path, force, run.path)
    require_whole(run, partial)
    nwb = build(run)
    _fix_object_ids(nwb, nwb.identifier)
    with atomic_path(path) as tmp:
        with NWBHDF5IO(str(tmp), mode="w") as io:
            io.write(nwb)
    return path
