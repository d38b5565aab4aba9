"""A recording of the live topics, the latched fault_state included (rclpy raw subscriptions written with the rosbags MCAP
writer, rosbag2 itself is not installable here) reads back with rosbags, which decodes every
message with the types registered from the .msg files in msg/."""

import os

from node_helpers import REPO, NodeProcess, reliable_qos, spin_until, unique_ns, wait_for_node

TOPICS = {
    "vibration": "gearbox_twin_msgs/msg/VibrationBatch",
    "mesh_forces": "gearbox_twin_msgs/msg/MeshForceBatch",
    "bearing_forces": "gearbox_twin_msgs/msg/BearingForceBatch",
    "load_sharing": "gearbox_twin_msgs/msg/LoadSharing",
    "energies": "gearbox_twin_msgs/msg/Energies",
    # ground truth, latched by the node: a recorder that joins late still gets it
    "fault_state": "gearbox_twin_msgs/msg/FaultState",
}


def latched_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
    )


def typestore_with_msgs():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    add = {}
    msg_dir = os.path.join(REPO, "msg", "msg")
    for f in sorted(os.listdir(msg_dir)):
        with open(os.path.join(msg_dir, f)) as fh:
            add.update(get_types_from_msg(fh.read(), f"gearbox_twin_msgs/msg/{f[:-4]}"))
    ts.register(add)
    return ts


def test_live_recording_reads_back_with_rosbags(ros_venv, private_netns, rclpy_node, tmp_path):
    import importlib

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    ns = unique_ns("bag")
    gb = NodeProcess(ns)
    raw = {k: [] for k in TOPICS}
    try:
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        for rel, ty in TOPICS.items():
            mod = importlib.import_module(ty.rsplit("/", 2)[0] + ".msg")
            cls = getattr(mod, ty.rsplit("/", 1)[1])
            rclpy_node.create_subscription(
                cls, gb.topic(rel), lambda data, rel=rel: raw[rel].append((rclpy_node.get_clock().now().nanoseconds, data)), latched_qos() if rel == "fault_state" else reliable_qos(100), raw=True
            )
        assert spin_until(rclpy_node, lambda: len(raw["vibration"]) >= 50 and all(raw.values()), 20.0), {k: len(v) for k, v in raw.items()}
    finally:
        assert gb.stop() == 0

    ts = typestore_with_msgs()
    bag = tmp_path / "live_bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {rel: w.add_connection(gb.topic(rel), ty, typestore=ts) for rel, ty in TOPICS.items()}
        for rel, items in raw.items():
            for t, data in items:
                w.write(conns[rel], t, bytes(data))
    counts = {rel: 0 for rel in TOPICS}
    with Reader(bag) as r:
        by_topic = {c.topic: c for c in r.connections}
        assert set(by_topic) == {gb.topic(rel) for rel in TOPICS}
        last_index = None
        for conn, t, data in r.messages():
            msg = ts.deserialize_cdr(data, conn.msgtype)
            rel = conn.topic.rsplit("/", 1)[1]
            counts[rel] += 1
            if rel == "vibration":
                assert len(msg.data) == msg.samples_per_channel * len(msg.channel_names)
                if last_index is not None:
                    assert msg.first_sample_index == last_index
                last_index = msg.first_sample_index + msg.samples_per_channel
            if rel == "fault_state":
                assert list(msg.faults) == []  # the healthy default
            if rel == "mesh_forces":
                assert len(msg.force_n) == msg.samples_per_mesh * len(msg.mesh_names)
    assert counts == {rel: len(v) for rel, v in raw.items()}
