"""Four gearboxes under different namespaces, started together, keep real time: each
delivers vibration data at the wall-clock rate without sample gaps, and each one's topics
stay in its own namespace. Duration GEARBOX_TWIN_MULTI_S (default 20 s)."""

import os
import time

from node_helpers import NodeProcess, spin_for, spin_until, unique_ns, wait_for_node

MULTI_S = float(os.environ.get("GEARBOX_TWIN_MULTI_S", "20"))


def test_four_namespaced_gearboxes_keep_real_time(ros_venv, private_netns, rclpy_node):
    from gearbox_twin_msgs.msg import VibrationBatch

    base = unique_ns("multi")
    nodes = [NodeProcess(f"{base}/gb{k}") for k in range(1, 5)]
    try:
        stats = {}
        for gb in nodes:
            d = stats[gb.namespace] = {"samples": 0, "gaps": 0, "next": None, "frames": set()}

            def cb(m, d=d):
                if d["next"] is not None and m.first_sample_index != d["next"]:
                    d["gaps"] += 1
                d["next"] = m.first_sample_index + m.samples_per_channel
                d["samples"] += m.samples_per_channel

            rclpy_node.create_subscription(VibrationBatch, gb.topic("vibration"), cb, 50)
        for gb in nodes:
            assert wait_for_node(rclpy_node, gb.namespace), gb.log_text()[-2000:]
        assert spin_until(rclpy_node, lambda: all(d["samples"] > 0 for d in stats.values()), 20.0)
        spin_for(rclpy_node, 3.0)
        s0 = {k: d["samples"] for k, d in stats.items()}
        g0 = {k: d["gaps"] for k, d in stats.items()}
        c0 = [gb.cpu_seconds() for gb in nodes]
        t0 = time.monotonic()
        spin_for(rclpy_node, MULTI_S)
        wall = time.monotonic() - t0
        cpu = [100 * (gb.cpu_seconds() - c) / wall for gb, c in zip(nodes, c0)]
        rates = {k: (d["samples"] - s0[k]) / 51200.0 / wall for k, d in stats.items()}
        print(f"4 gearboxes, {wall:.1f} s: data rate / wall {rates}, CPU % of one core {[round(c, 1) for c in cpu]}")
        for k, d in stats.items():
            assert d["gaps"] == g0[k], f"{k}: sample gaps"
            assert abs(rates[k] - 1.0) < 0.05, f"{k}: {rates[k]:.3f} s of data per wall second"
        topics = dict(rclpy_node.get_topic_names_and_types())
        for gb in nodes:
            assert gb.topic("mesh_forces") in topics
    finally:
        for gb in nodes:
            assert gb.stop() == 0, gb.log_text()[-2000:]
