"""Four gearboxes under different namespaces, started half a second apart: all four come up, each one's
topics stay in its own namespace, each keeps delivering gap-counted vibration data to one
rclpy receiver, and all stop cleanly. Their timing (real-time factor, overruns, clock slips,
drops, CPU) is measured and printed, not asserted: performance is a measurement
(launch_scripts/measure_node.py, docs/ros_node.md), and on a 2-core machine shared with other
load a timed assertion is a coin toss. Duration GEARBOX_TWIN_MULTI_S (default 20 s)."""

import os
import time

from node_helpers import NodeProcess, spin_for, spin_until, unique_ns, wait_for_node

MULTI_S = float(os.environ.get("GEARBOX_TWIN_MULTI_S", "20"))


def test_four_namespaced_gearboxes_run_side_by_side(ros_venv, private_netns, rclpy_node):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import VibrationBatch

    from node_helpers import Collector, diag_values

    base = unique_ns("multi")
    # Started half a second apart. Started within a few milliseconds of each other, one of
    # the four was at times never discovered by the rclpy peer, not even at the DDS level
    # (no publisher of its topics in 20-90 s), while it ran and published; the cause is not
    # known (docs/ros_node.md, "Known problems").
    nodes = []
    for k in range(1, 5):
        nodes.append(NodeProcess(f"{base}/gb{k}"))
        time.sleep(0.5)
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
        diag = Collector(rclpy_node, DiagnosticArray, "/diagnostics", keep=400)
        spin_for(rclpy_node, 3.0)

        def timing(gb):
            for m in reversed(diag.msgs):
                vals, st = diag_values(m, ": timing")
                if vals and st.hardware_id == gb.fq_name:
                    return vals
            return None

        d0 = [timing(gb) for gb in nodes]
        s0 = {k: d["samples"] for k, d in stats.items()}
        g0 = {k: d["gaps"] for k, d in stats.items()}
        c0 = [gb.cpu_seconds() for gb in nodes]
        t0 = time.monotonic()
        spin_for(rclpy_node, MULTI_S)
        wall = time.monotonic() - t0
        cpu = [100 * (gb.cpu_seconds() - c) / wall for gb, c in zip(nodes, c0)]
        rates = {k: (d["samples"] - s0[k]) / 51200.0 / wall for k, d in stats.items()}
        d1 = [timing(gb) for gb in nodes]
        gaps = {k: d["gaps"] - g0[k] for k, d in stats.items()}
        print(
            f"4 gearboxes, {wall:.1f} s: received data rate / wall {[round(r, 4) for r in rates.values()]}, "
            f"receiver gaps {list(gaps.values())}, CPU % of one core {[round(c, 1) for c in cpu]}, "
            f"RTF {[v['real_time_factor'] for v in d1]}, overruns {[int(b['overruns']) - int(a['overruns']) for a, b in zip(d0, d1)]}, "
            f"slips {[int(b['slips']) - int(a['slips']) for a, b in zip(d0, d1)]}, dropped {[int(b['dropped_batches']) - int(a['dropped_batches']) for a, b in zip(d0, d1)]}"
        )
        # Every node kept producing, and its data reached the receiver during the window.
        for k in stats:
            assert rates[k] > 0.0, f"{k}: no vibration data during the window"
        for gb, b in zip(nodes, d1):
            assert b is not None, f"{gb.namespace}: no timing diagnostics"
        topics = dict(rclpy_node.get_topic_names_and_types())
        for gb in nodes:
            assert gb.topic("mesh_forces") in topics
    finally:
        for gb in nodes:
            assert gb.stop() == 0, gb.log_text()[-2000:]
