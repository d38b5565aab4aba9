"""One solver path: the node fed an input history and an offline run of the same history give
the same samples (issue 13).

The node runs in `time_mode: external`, so this test decides when simulated time advances: it
advances the /clock to 0.1 s, changes the inputs (input speed and load torque, published
from rclpy and confirmed in /diagnostics while the node waits for the clock), advances to
0.2 s, changes the load again and advances to 0.3 s. The node applies the targets it has
received at the start of its next chunk, so the history is known exactly: targets after
samples 5120 and 10240. `gearbox_twin run --inputs` replays it offline with the same engine
settings (the `gearbox.*` entries of config/gearbox_twin_node.yaml), and every vibration and
mesh-force sample of the node is compared with the offline bag's by sample index, to 1e-9
relative (they are the same engine and batching code, so they are expected to be equal)."""

import math
import os
import subprocess

import yaml

from node_helpers import CONFIG, Collector, NodeProcess, diag_values, reliable_qos, spin_for, spin_until
from node_helpers import unique_ns, wait_for_node
from test_offline_bag import cli_binary, typestore_with_msgs

FS = 51200
SEGMENTS = [
    # (simulated end of the segment [s], targets applied at its start: speed [rad/s], torque [N m])
    (0.1, None),
    (0.2, (800.0, 6000.0)),
    (0.3, (800.0, 3000.0)),
]
REL_TOL = 1e-9


def gearbox_overrides(path=CONFIG):
    """`--set PATH=VALUE` for every gearbox.* entry of the node's parameter file."""
    with open(path) as f:
        doc = yaml.safe_load(f)
    params = doc["gearbox_twin"]["ros__parameters"].get("gearbox", {})
    out = []

    def walk(prefix, v):
        if isinstance(v, dict):
            for k, c in v.items():
                walk(f"{prefix}.{k}" if prefix else k, c)
        else:
            out.append(f"{prefix}={v}")

    walk("", params)
    return out


def per_sample(msgs, first, count, data):
    """index -> tuple of the values of one sample, from batch messages."""
    out = {}
    for m in msgs:
        n, f = count(m), first(m)
        d = list(data(m))
        width = len(d) // n if n else 0
        for k in range(n):
            out[f + k] = tuple(d[k * width : (k + 1) * width])
    return out


def max_rel_diff(a, b):
    worst = 0.0
    for i in a:
        for x, y in zip(a[i], b[i]):
            scale = max(abs(x), abs(y), 1e-300)
            worst = max(worst, abs(x - y) / scale if (x != y) else 0.0)
    return worst


def clock_msg(t):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    c = Clock()
    sec = math.floor(t)
    c.clock = Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))
    return c


def test_node_and_offline_replay_give_the_same_samples(ros_venv, private_netns, rclpy_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import MeshForceBatch, VibrationBatch
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    ns = unique_ns("replay")
    gb = NodeProcess(ns, extra_args=["-p", "time_mode:=external"])
    try:
        vib = Collector(rclpy_node, VibrationBatch, gb.topic("vibration"), qos=reliable_qos(500))
        mesh = Collector(rclpy_node, MeshForceBatch, gb.topic("mesh_forces"), qos=reliable_qos(500))
        diag = Collector(rclpy_node, DiagnosticArray, "/diagnostics", keep=10)
        clock_pub = rclpy_node.create_publisher(Clock, "/clock", reliable_qos(10))
        speed = rclpy_node.create_publisher(Float64, gb.topic("input_speed"), reliable_qos(10))
        torque = rclpy_node.create_publisher(Float64, gb.topic("load_torque"), reliable_qos(10))
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert spin_until(
            rclpy_node,
            lambda: min(p.get_subscription_count() for p in (clock_pub, speed, torque)) > 0,
            15.0,
        ), "the node's /clock and input subscriptions did not match"
        base = 1000.0
        clock_pub.publish(clock_msg(base))  # the epoch: simulated time 0
        spin_for(rclpy_node, 0.5)

        def covered():
            return max((m.first_sample_index + m.samples_per_channel - 1 for m in vib.msgs), default=0)

        def targets():
            for m in reversed(diag.msgs):
                vals, st = diag_values(m, ": inputs")
                if vals:
                    return float(vals["target_speed_rad_s"]), float(vals["target_torque_n_m"])
            return None

        history = []
        prev_end = 0
        for end_s, change in SEGMENTS:
            if change is not None:
                s, t = change
                for _ in range(3):
                    speed.publish(Float64(data=s))
                    torque.publish(Float64(data=t))
                    spin_for(rclpy_node, 0.05)
                assert spin_until(rclpy_node, lambda: targets() == (s, t), 10.0), targets()
                history.append((prev_end, s, t))
            end = round(end_s * FS)
            # just past the segment's end, short of the next chunk (5 ms): the node stops there
            clock_pub.publish(clock_msg(base + end_s + 0.001))
            assert spin_until(rclpy_node, lambda: covered() >= end, 20.0), (covered(), end)
            spin_for(rclpy_node, 0.3)
            assert covered() == end, f"the node ran past the clock: {covered()} > {end}"
            prev_end = end
        spin_for(rclpy_node, 0.5)
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]

    # the same history offline
    sched = tmp_path / "inputs.csv"
    sched.write_text(
        "after_sample,input_speed_rad_s,load_torque_n_m\n"
        + "".join(f"{a},{s!r},{t!r}\n" for a, s, t in history)
    )
    out = tmp_path / "offline"
    cmd = [cli_binary(), "run", "--duration", str(SEGMENTS[-1][0]), "--out", str(out), "--inputs", str(sched)]
    for o in gearbox_overrides():
        cmd += ["--set", o]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr

    from pathlib import Path

    from rosbags.rosbag2 import Reader

    ts = typestore_with_msgs()
    offline = {"/vibration": [], "/mesh_forces": []}
    with Reader(Path(out / "bag")) as reader:
        conns = [c for c in reader.connections if c.topic in offline]
        for c, _, raw in reader.messages(connections=conns):
            offline[c.topic].append(ts.deserialize_cdr(raw, c.msgtype))

    n_vib = round(SEGMENTS[-1][0] * FS)
    node_v = per_sample(vib.msgs, lambda m: m.first_sample_index, lambda m: m.samples_per_channel, lambda m: m.data)
    off_v = per_sample(offline["/vibration"], lambda m: m.first_sample_index, lambda m: m.samples_per_channel, lambda m: m.data)
    assert sorted(node_v) == list(range(1, n_vib + 1)), "the node's vibration samples are not contiguous"
    assert sorted(off_v) == sorted(node_v)
    dv = max_rel_diff(node_v, off_v)

    node_m = per_sample(mesh.msgs, lambda m: m.first_sample_index, lambda m: m.samples_per_mesh, lambda m: m.force_n)
    off_m = per_sample(offline["/mesh_forces"], lambda m: m.first_sample_index, lambda m: m.samples_per_mesh, lambda m: m.force_n)
    common = sorted(set(node_m) & set(off_m))
    assert len(common) >= 0.99 * len(off_m) > 0, (len(node_m), len(off_m))
    dm = max_rel_diff({i: node_m[i] for i in common}, off_m)
    # the inputs did change the response: the last segment's mean mesh force follows the load
    seg = lambda lo, hi: [sum(off_m[i]) for i in common if lo <= i / 5120 < hi]
    mean = lambda xs: sum(xs) / len(xs)
    assert mean(seg(0.28, 0.3)) < 0.5 * mean(seg(0.08, 0.1)), "the replayed load change has no effect"
    print(f"\nreplay: {len(node_v)} vibration samples, max rel. difference {dv:.3g}; "
          f"{len(common)} mesh-force samples, max rel. difference {dm:.3g}; history {history}")
    assert dv <= REL_TOL and dm <= REL_TOL, (dv, dm)
