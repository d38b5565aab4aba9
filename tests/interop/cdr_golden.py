#!/usr/bin/env python3
"""Golden CDR bytes of gearbox_twin_msgs, as serialized by rclpy (ROS 2 Jazzy, Fast DDS).

For each message type in msg/msg/ this module defines ONE deterministic sample message
(``SAMPLES`` below: the documented contents) and prints the bytes that
``rclpy.serialization.serialize_message`` makes of it, as lowercase hex. The Rust side
serializes the same contents with its own code and compares against this output.

The bytes are what goes on the wire / into a rosbag2: a 4-byte encapsulation header
(00 01 00 00 = plain CDR, little endian) followed by the CDR body, fields in .msg order,
each primitive aligned to its own size (8 for 64-bit types) relative to the body start,
strings as uint32 length (including the terminating NUL) + bytes + NUL, sequences as uint32
count + elements.

Padding: Fast CDR (rclpy's serializer) does NOT zero the alignment padding bytes; they hold
whatever was in its buffer and change from run to run. The golden output therefore has every
padding byte set to 0 (what the Rust encoder and rosbags write). The padding positions come
from an independent little CDR encoder below (``encode_cdr``, driven by the .msg files), and
``golden_bytes`` checks that rclpy's bytes agree with it at every non-padding position, so the
printed hex is rclpy's serialization, made deterministic. ``--raw`` prints rclpy's bytes as is.

Usage (run with the venv's python, inside launch_scripts/netns.sh like any rclpy program):
    cdr_golden.py VibrationBatch                   hex of one type's sample
    cdr_golden.py gearbox_twin_msgs/msg/Energies   full type names work too
    cdr_golden.py --all                            "TYPE HEX" lines for every type
                                                   (= tests/interop/golden_cdr.txt)
    cdr_golden.py --show VibrationBatch            the sample's contents as JSON
    cdr_golden.py --list                           the type names
    cdr_golden.py --raw VibrationBatch             rclpy's bytes unmodified (padding garbage)

All float values are exactly representable in binary (multiples of powers of two), so a
decimal literal on the other side gives the same bits.
"""

import argparse
import json
import os
import struct
import sys

PACKAGE = "gearbox_twin_msgs"

# Common header of every sample: stamp 12 s + 345 ns, frame "gearbox".
HEADER = {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "gearbox"}

# The documented sample contents, per type. Keys are field names in .msg order; nested
# messages are dicts. Arrays are sample-major where the .msg says so.
SAMPLES = {
    "VibrationBatch": {
        "header": HEADER,
        "sample_rate_hz": 51200.0,
        "first_sample_index": 7,
        "samples_per_channel": 3,
        "channel_names": ["housing_acc_radial_0deg", "housing_acc_radial_90deg"],
        "frame_ids": ["housing_0deg", "housing_90deg"],
        "units": ["m/s^2", "m/s^2"],
        # data[k * 2 + c] = 0.25 * (k * 2 + c) - 0.5, k = 0..2, c = 0..1
        "data": [-0.5, -0.25, 0.0, 0.25, 0.5, 0.75],
    },
    "MeshForceBatch": {
        "header": HEADER,
        "sample_rate_hz": 51200.0,
        "first_sample_index": 7,
        "samples_per_mesh": 2,
        "mesh_names": ["sun_planet1_left", "ring_planet1_right"],
        "force_n": [1500.5, -2.25, 0.0, 31250.0],
        "deflection_m": [0.0009765625, -0.0001220703125, 0.0, 0.000030517578125],
        "contact_state": [1, 2, 0, 1],
    },
    "BearingForceBatch": {
        "header": HEADER,
        "sample_rate_hz": 5120.0,
        "first_sample_index": 7,
        "samples_per_row": 2,
        "row_names": ["planet1_bearing_left_radial_n", "input_shaft_rz_n_m"],
        "units": ["N", "N m"],
        "load": [1500.5, -2.25, 0.0, 31250.0],
    },
    "LoadSharing": {
        "header": HEADER,
        "window_s": 0.5,
        "planet_names": ["planet1", "planet2"],
        "sun_left": [1.0625, 0.9375],
        "sun_right": [1.125, 0.875],
        "ring_left": [1.03125, 0.96875],
        "ring_right": [1.25, 0.75],
        "sun_left_mean": [1.0, 1.0],
        "sun_right_mean": [1.0078125, 0.9921875],
        "ring_left_mean": [0.5, 1.5],
        "ring_right_mean": [1.015625, 0.984375],
        "b_s": 1.0625,
        "b_s_prime": 1.125,
        "b_r": 1.03125,
        "b_r_prime": 1.25,
    },
    "Energies": {
        "header": HEADER,
        "body_names": ["sun", "planet1"],
        "kinetic_energy_j": [0.5, 0.125],
        "support_names": ["sun_bearing"],
        "support_strain_energy_j": [0.03125],
        "mesh_names": ["sun_planet1_left"],
        "mesh_strain_energy_j": [2.5],
    },
    "Fault": {
        "name": "tooth_crack@sun#3",
        "kind": "tooth_crack",
        "member": "sun",
        "tooth": 3,
        "severity": 0.5,
        "current_severity": 0.25,
        "onset_s": 0.125,
        "ramp_s": 1.5,
        "active": True,
    },
    "FaultState": {
        "header": HEADER,
        "sim_time_s": 2.75,
        "faults": [
            {
                "name": "tooth_crack@sun#3", "kind": "tooth_crack", "member": "sun",
                "tooth": 3, "severity": 0.5, "current_severity": 0.25, "onset_s": 0.125,
                "ramp_s": 1.5, "active": True,
            },
            {
                "name": "wear@ring", "kind": "wear", "member": "ring", "tooth": -1,
                "severity": 0.0000152587890625, "current_severity": 0.0, "onset_s": 4.0,
                "ramp_s": 0.0, "active": False,
            },
        ],
    },
    "ConditionFeatures": {
        "header": HEADER,
        "window_s": 1.0,
        "mesh_frequency_hz": 7200.0,
        "channel_names": ["acc_planet1", "acc_top"],
        "rms": [3.5, 2.25],
        "peak": [12.5, 8.0],
        "crest_factor": [3.5714111328125, 3.5555419921875],
        "kurtosis": [3.0625, 2.875],
        "mesh_harmonics": 2,
        "mesh_harmonic_amplitudes": [1.5, 0.25, 1.125, 0.125],
        "sideband_energy_sun": [0.0625, 0.03125],
        "sideband_energy_planet": [0.015625, 0.0078125],
        "sideband_energy_ring": [0.00390625, 0.001953125],
        "members": ["sun", "ring"],
        "revolutions": [150, 59, 150, 59],
        "fm0": [3.25, 2.5, 3.125, 2.375],
        "fm4": [2.75, 4.5, 2.8125, 4.25],
        "residual_kurtosis": [2.75, 4.5, 2.8125, 4.25],
    },
}


# Directory of the .msg files: <repo>/msg/msg (this file is <repo>/tests/interop/cdr_golden.py).
MSG_DIR = os.environ.get(
    "GEARBOX_TWIN_MSG_DIR",
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "msg", "msg"),
)

# Definitions of the dependencies used by the .msg files.
BUILTIN_DEFS = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
}

# primitive type -> (struct format, size)
PRIMITIVES = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4), "int32": ("i", 4),
    "uint64": ("Q", 8), "int64": ("q", 8), "float32": ("f", 4), "float64": ("d", 8),
}


def parse_msg(text):
    """Fields [(type, name, array)] of a .msg text; array is None, -1 (unbounded) or N.

    Constants (``TYPE NAME=VALUE``), comments and blank lines are skipped.
    """
    fields = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype, rest = line.split(None, 1)
        if "=" in rest:
            continue  # a constant
        name = rest.split()[0]
        array = None
        if "[" in ftype:
            ftype, bound = ftype[:-1].split("[", 1)
            # unbounded T[] and bounded T[<=N] are both sequences (count + elements)
            array = -1 if bound == "" or bound.startswith("<=") else int(bound)
        if ftype.startswith("string<="):
            ftype = "string"  # a bounded string is encoded like a string
        fields.append((ftype, name, array))
    return fields


def msg_fields(type_name):
    """Fields of a gearbox_twin_msgs type or of a dependency in BUILTIN_DEFS."""
    if type_name in BUILTIN_DEFS:
        return parse_msg(BUILTIN_DEFS[type_name])
    with open(os.path.join(MSG_DIR, short_name(type_name) + ".msg"), encoding="utf-8") as f:
        return parse_msg(f.read())


def msg_types_on_disk():
    """Names of the .msg files in msg/msg/, sorted."""
    return sorted(f[:-4] for f in os.listdir(MSG_DIR) if f.endswith(".msg"))


class _CdrWriter:
    """Little-endian plain CDR (XCDR1) writer that records which bytes are padding."""

    def __init__(self):
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.pad = [False] * 4

    def _align(self, n):
        while (len(self.buf) - 4) % n:
            self.buf.append(0)
            self.pad.append(True)

    def _put(self, data):
        self.buf += data
        self.pad += [False] * len(data)

    def primitive(self, ftype, value):
        fmt, size = PRIMITIVES[ftype]
        self._align(size)
        self._put(struct.pack("<" + fmt, value))

    def string(self, value):
        data = value.encode("utf-8") + b"\x00"
        self.primitive("uint32", len(data))
        self._put(data)


def _encode_value(w, ftype, value):
    if ftype in PRIMITIVES:
        w.primitive(ftype, value)
    elif ftype == "string":
        w.string(value)
    else:
        full = {"Header": "std_msgs/Header"}.get(ftype, ftype)
        for sub_type, sub_name, sub_array in msg_fields(full):
            _encode_field(w, sub_type, sub_array, value[sub_name])


def _encode_field(w, ftype, array, value):
    if array is None:
        _encode_value(w, ftype, value)
        return
    if array == -1:
        w.primitive("uint32", len(value))
    elif len(value) != array:
        raise ValueError(f"fixed array of {array} {ftype} has {len(value)} values")
    for item in value:
        _encode_value(w, ftype, item)


def encode_cdr(type_name, values=None):
    """Independent CDR encoding of a sample dict: (bytes with zero padding, padding mask)."""
    name = short_name(type_name)
    values = SAMPLES[name] if values is None else values
    w = _CdrWriter()
    for ftype, fname, array in msg_fields(name):
        _encode_field(w, ftype, array, values[fname])
    return bytes(w.buf), w.pad


def short_name(type_name):
    """'gearbox_twin_msgs/msg/X', 'gearbox_twin_msgs/X' or 'X' -> 'X'."""
    name = type_name.rsplit("/", 1)[-1]
    if name not in SAMPLES:
        raise KeyError(
            f"unknown message type {type_name!r}; known: {', '.join(sorted(SAMPLES))}"
        )
    return name


def message_class(type_name):
    import importlib

    module = importlib.import_module(f"{PACKAGE}.msg")
    return getattr(module, short_name(type_name))


def _fill(msg, values):
    """Set the fields of a ROS message object from a dict (recursing into sub-messages and
    into arrays of sub-messages, e.g. FaultState.faults)."""
    for field, value in values.items():
        if isinstance(value, dict):
            _fill(getattr(msg, field), value)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            item_type = type(msg).SLOT_TYPES[list(type(msg).get_fields_and_field_types()).index(field)]
            module = __import__(".".join(item_type.value_type.namespaces), fromlist=["x"])
            cls = getattr(module, item_type.value_type.name)
            setattr(msg, field, [_fill(cls(), v) for v in value])
        else:
            setattr(msg, field, value)
    return msg


def build_sample(type_name):
    """The deterministic sample message (an rclpy message object) of a type."""
    name = short_name(type_name)
    return _fill(message_class(name)(), SAMPLES[name])


def raw_bytes(type_name):
    """rclpy's CDR serialization of the sample, as is (padding bytes undefined)."""
    from rclpy.serialization import serialize_message

    return serialize_message(build_sample(type_name))


def golden_bytes(type_name):
    """rclpy's CDR serialization of the sample with the padding bytes zeroed.

    Raises AssertionError if rclpy's bytes differ from the independent encoder anywhere
    outside the padding.
    """
    raw = raw_bytes(type_name)
    expected, pad = encode_cdr(type_name)
    if len(raw) != len(expected):
        raise AssertionError(
            f"{type_name}: rclpy made {len(raw)} bytes, the .msg-driven encoder {len(expected)}"
        )
    bad = [i for i, (a, b) in enumerate(zip(raw, expected)) if not pad[i] and a != b]
    if bad:
        raise AssertionError(f"{type_name}: rclpy and the encoder differ at byte offsets {bad[:10]}")
    return bytes(0 if pad[i] else b for i, b in enumerate(raw))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("type", nargs="?", help="message type, e.g. VibrationBatch")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--all", action="store_true", help="print 'TYPE HEX' for every type")
    group.add_argument("--show", action="store_true", help="print the sample contents as JSON")
    group.add_argument("--list", action="store_true", help="print the known type names")
    group.add_argument("--raw", action="store_true", help="rclpy's bytes, padding not zeroed")
    args = parser.parse_args(argv)

    try:
        if args.list:
            print("\n".join(f"{PACKAGE}/msg/{n}" for n in SAMPLES))
        elif args.all:
            print("# Golden CDR (hex, padding zeroed) of the gearbox_twin_msgs samples of")
            print("# tests/interop/cdr_golden.py, serialized by rclpy (ROS 2 Jazzy). Regenerate:")
            print("#   launch_scripts/netns.sh '.venv-ros/bin/python tests/interop/cdr_golden.py --all'"
                  " > tests/interop/golden_cdr.txt")
            for name in SAMPLES:
                print(f"{PACKAGE}/msg/{name} {golden_bytes(name).hex()}")
        elif args.type is None:
            parser.error("give a message type, or --all / --list")
        elif args.raw:
            print(raw_bytes(args.type).hex())
        elif args.show:
            print(json.dumps(SAMPLES[short_name(args.type)], indent=2))
        else:
            print(golden_bytes(args.type).hex())
    except KeyError as err:
        print(f"cdr_golden.py: {err.args[0]}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
