"""gearbox_twin_msgs with real ROS 2 Jazzy (rclpy + Fast DDS) and rosbags.

Checks, for every .msg file in msg/msg/:
* rclpy imports the type, with its C type support, and its fields are those of the .msg file;
* the deterministic sample of cdr_golden.py serializes with rclpy, deserializes back equal, and
  its bytes agree with an independent .msg-driven CDR encoder and with rosbags;
* the sample goes through DDS (publisher -> subscription over loopback) unchanged;
* the golden hex committed in golden_cdr.txt (what the Rust side compares against) is current.
Run with tests/interop/run.sh (venv + private network namespace).
"""

import os
import struct
import time

import pytest

import cdr_golden

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDEN_FILE = os.path.join(HERE, "golden_cdr.txt")
TYPES = cdr_golden.msg_types_on_disk()


def test_every_msg_file_has_a_golden_sample():
    assert TYPES, f"no .msg files found in {cdr_golden.MSG_DIR}"
    assert TYPES == sorted(cdr_golden.SAMPLES), (
        "every msg/msg/*.msg needs a sample in tests/interop/cdr_golden.py SAMPLES"
    )


@pytest.mark.parametrize("name", TYPES)
def test_rclpy_imports_type(msgs, name):
    from rclpy.type_support import check_for_type_support

    cls = getattr(msgs, name)
    check_for_type_support(cls)  # raises if the C type support did not load
    assert cls.__module__.startswith("gearbox_twin_msgs.msg")
    fields = list(cls.get_fields_and_field_types())
    assert fields == [f[1] for f in cdr_golden.msg_fields(name)]


@pytest.mark.parametrize("name", TYPES)
def test_serialize_roundtrip_and_independent_encoder(ros_venv, name):
    from rclpy.serialization import deserialize_message, serialize_message

    sample = cdr_golden.build_sample(name)
    raw = serialize_message(sample)
    assert isinstance(raw, bytes) and len(raw) > 4
    assert raw[:4] == b"\x00\x01\x00\x00", "expected plain CDR, little endian"
    back = deserialize_message(raw, type(sample))
    assert back == sample
    # golden_bytes() compares rclpy with the .msg-driven encoder outside the padding.
    golden = cdr_golden.golden_bytes(name)
    assert golden == cdr_golden.encode_cdr(name)[0]
    assert deserialize_message(golden, type(sample)) == sample


def test_vibration_batch_known_content(ros_venv):
    """Spot-check VibrationBatch's bytes field by field at their CDR offsets."""
    from rclpy.serialization import serialize_message

    raw = serialize_message(cdr_golden.build_sample("VibrationBatch"))
    body = raw[4:]
    assert struct.unpack_from("<iI", body, 0) == (12, 345)  # header.stamp
    assert struct.unpack_from("<I", body, 8) == (8,)  # len("gearbox") + NUL
    assert body[12:20] == b"gearbox\x00"
    # offset 20 -> padded to 24 for the float64
    assert struct.unpack_from("<d", body, 24) == (51200.0,)
    assert struct.unpack_from("<Q", body, 32) == (7,)  # first_sample_index
    assert struct.unpack_from("<I", body, 40) == (3,)  # samples_per_channel
    assert struct.unpack_from("<I", body, 44) == (2,)  # channel_names count
    # data: the last 6 float64 of the message, preceded by their count
    data = cdr_golden.SAMPLES["VibrationBatch"]["data"]
    assert struct.unpack_from("<6d", raw, len(raw) - 48) == tuple(data)
    assert struct.unpack_from("<I", raw, len(raw) - 48 - 4) == (6,)  # data count
    assert len(raw) == 236


def _rosbags_value(typestore, ftype, array, value):
    import numpy as np

    dtypes = {
        "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "uint8": np.uint8,
        "int8": np.int8, "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32,
        "int32": np.int32, "uint64": np.uint64, "int64": np.int64, "float32": np.float32,
        "float64": np.float64,
    }
    if array is not None and ftype in dtypes:
        return np.array(value, dtype=dtypes[ftype])
    if array is not None:
        return [_rosbags_value(typestore, ftype, None, v) for v in value]
    if isinstance(value, dict):
        full = {"Header": "std_msgs/Header"}.get(ftype, ftype)
        if "/" not in full:
            full = f"{cdr_golden.PACKAGE}/{full}"  # a type of this package (FaultState.faults)
        cls = typestore.types[full.replace("/", "/msg/", 1)]
        return cls(**{
            n: _rosbags_value(typestore, t, a, value[n]) for t, n, a in cdr_golden.msg_fields(full)
        })
    return value


@pytest.mark.parametrize("name", TYPES)
def test_rosbags_serializes_the_same_bytes(ros_venv, name):
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    typestore = get_typestore(Stores.ROS2_JAZZY)
    for other in TYPES:
        with open(os.path.join(cdr_golden.MSG_DIR, other + ".msg"), encoding="utf-8") as f:
            typestore.register(get_types_from_msg(f.read(), f"gearbox_twin_msgs/msg/{other}"))
    typename = f"gearbox_twin_msgs/msg/{name}"
    values = cdr_golden.SAMPLES[name]
    msg = typestore.types[typename](**{
        n: _rosbags_value(typestore, t, a, values[n]) for t, n, a in cdr_golden.msg_fields(name)
    })
    assert bytes(typestore.serialize_cdr(msg, typename)) == cdr_golden.golden_bytes(name)


@pytest.mark.parametrize("name", TYPES)
def test_publish_subscribe_over_dds(rclpy_node, msgs, name):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    topic = f"interop_{name.lower()}"
    received = []
    cls = getattr(msgs, name)
    rclpy_node.create_subscription(cls, topic, received.append, qos)
    pub = rclpy_node.create_publisher(cls, topic, qos)
    executor = SingleThreadedExecutor(context=rclpy_node.context)
    executor.add_node(rclpy_node)
    sample = cdr_golden.build_sample(name)
    deadline = time.monotonic() + 10.0
    try:
        while not received and time.monotonic() < deadline:
            if pub.get_subscription_count() > 0:
                pub.publish(sample)
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
    assert received, f"no {name} received within 10 s over DDS on loopback"
    assert received[0] == sample


def test_committed_golden_file_is_current(ros_venv):
    """golden_cdr.txt (read by the Rust tests) must equal `cdr_golden.py --all`."""
    expected = "".join(
        f"gearbox_twin_msgs/msg/{n} {cdr_golden.golden_bytes(n).hex()}\n" for n in cdr_golden.SAMPLES
    )
    with open(GOLDEN_FILE, encoding="utf-8") as f:
        committed = "".join(line for line in f if line.strip() and not line.startswith("#"))
    assert committed == expected, (
        "tests/interop/golden_cdr.txt is stale: regenerate it with "
        "launch_scripts/netns.sh 'tests/interop/cdr_golden.py --all' (see its header)"
    )
