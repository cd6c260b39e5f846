"""The MCAP export, decoded by an independent reader: rosbags, with ROS 2 Humble's own
message definitions for the standard types."""

from collections import Counter

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")


@pytest.fixture(scope="module")
def mcap_file(export_run, tmp_path_factory):
    from snn_rat.export.mcap import write

    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    return path, write(export_run, path)


def _decode(path):
    """Every message of the file as (topic, log time ns, decoded message)."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    out = []
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema in reader.get_summary().schemas.values():
            if schema.name.startswith("snn_rat_msgs/"):  # the circuit's own types, from their embedded text
                store.register(get_types_from_msg(schema.data.decode().split("=" * 80)[0], schema.name))
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            out.append((channel.topic, message.log_time, store.deserialize_cdr(message.data, schema.name)))
    return out


def test_every_message_decodes_and_counts_follow_the_rates(export_run, mcap_file):
    path, counts = mcap_file
    msgs = _decode(path)
    got = Counter(topic for topic, _, _ in msgs)
    assert dict(got) == counts
    run = export_run
    durations = [len(run.phase(p).t) * 0.05 for p in run.phases]
    rates = {"/scan": 10.0, "/camera/image/compressed": 10.0, "/odometry/estimate": 20.0, "/odometry/truth": 20.0,
             "/tf": 20.0, "/snn/spikes": 20.0, "/snn/weights": 20.0}
    for topic, rate in rates.items():
        assert abs(got[topic] - sum(rate * d for d in durations)) <= len(durations), topic
    assert abs(got["/imu"] - sum(200.0 * d for d in durations)) <= len(durations)
    assert got["/arena"] == len(run.phases) and got["/tf_static"] == 1
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)


def test_messages_carry_the_runs_data(export_run, mcap_file):
    path, _ = mcap_file
    run = export_run
    msgs = _decode(path)
    scans = [m for topic, _, m in msgs if topic == "/scan"]
    view = run.phase("training")
    k = 37
    assert np.array_equal(np.asarray(scans[k].ranges), view["lidar_ranges"][k])
    assert scans[k].header.stamp.sec * 1e9 + scans[k].header.stamp.nanosec == pytest.approx(view["lidar_t"][k] * 1e9)
    assert scans[k].header.frame_id == "lidar_link"
    assert len(scans[k].ranges) == 271

    spikes = [m for topic, _, m in msgs if topic == "/snn/spikes"]
    total = sum(len(run.phase(p)["spike_t"]) for p in run.phases)
    assert sum(len(m.times) for m in spikes) == total
    motion = spikes[0].neurons.index("motion")
    n_motion = sum(int(np.sum(np.asarray(m.neuron_index) == motion)) for m in spikes)
    assert n_motion == sum(len(run.spikes(p)["motion"]) for p in run.phases)

    odo = [m for topic, _, m in msgs if topic == "/odometry/truth"]
    assert odo[100].pose.pose.position.x == view.stream("x")[100]
    tf = [m for topic, _, m in msgs if topic == "/tf"][100]
    assert [t.child_frame_id for t in tf.transforms] == ["odom", "base_link"]
    # map -> odom -> base_link composes to the estimate
    (c, o) = tf.transforms
    cyaw = 2 * np.arctan2(c.transform.rotation.z, c.transform.rotation.w)
    ox, oy = o.transform.translation.x, o.transform.translation.y
    x = c.transform.translation.x + np.cos(cyaw) * ox - np.sin(cyaw) * oy
    assert x == pytest.approx(view.stream("pose_x")[100], abs=1e-9)

    import cv2

    image = [m for topic, _, m in msgs if topic == "/camera/image/compressed"][5]
    assert image.format == "jpeg"
    assert cv2.imdecode(np.asarray(image.data, dtype=np.uint8), cv2.IMREAD_COLOR).shape == (48, 64, 3)
    weights = [m for topic, _, m in msgs if topic == "/snn/weights"]
    assert weights[-1].labels == ["color->motion"]
    markers = [m for topic, _, m in msgs if topic == "/arena"][0].markers
    assert {m.ns for m in markers} >= {"wall", "arcs", "bumpers"}


def test_same_run_same_bytes(export_run, mcap_file, tmp_path):
    from snn_rat.export.mcap import write

    write(export_run, tmp_path / "again.mcap")
    assert (tmp_path / "again.mcap").read_bytes() == mcap_file[0].read_bytes()
