"""A soak of at least a minute at real time: every vibration and mesh-force batch arrives,
with no sample gaps, stamps track the wall clock, the real-time factor stays at 1, and the
node's memory stays flat. Duration: GEARBOX_TWIN_SOAK_S (default 65 s, at least 60)."""

import os
import statistics
import time

import pytest

from node_helpers import Collector, NodeProcess, diag_values, spin_for, spin_until, unique_ns, wait_for_node

SOAK_S = max(60.0, float(os.environ.get("GEARBOX_TWIN_SOAK_S", "65")))


class GapCounter:
    def __init__(self, node, msg_type, topic, count_attr):
        self.n = 0
        self.samples = 0
        self.gaps = []
        self.next = None
        self.first_stamp = None
        self.last_stamp_err = 0.0
        self.count_attr = count_attr
        self.sub = node.create_subscription(msg_type, topic, self._cb, 200)

    def _cb(self, m):
        count = getattr(m, self.count_attr)
        if self.next is not None and m.first_sample_index != self.next:
            self.gaps.append((self.next, m.first_sample_index))
        self.next = m.first_sample_index + count
        self.n += 1
        self.samples += count
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        self.last_stamp_err = time.time() - stamp  # wall minus stamp of first sample


def test_soak_real_time_no_gaps_flat_memory(ros_venv, private_netns, rclpy_node):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import MeshForceBatch, VibrationBatch

    ns = unique_ns("soak")
    gb = NodeProcess(ns)
    try:
        vib = GapCounter(rclpy_node, VibrationBatch, gb.topic("vibration"), "samples_per_channel")
        mesh = GapCounter(rclpy_node, MeshForceBatch, gb.topic("mesh_forces"), "samples_per_mesh")
        diag = Collector(rclpy_node, DiagnosticArray, "/diagnostics", keep=200)
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert spin_until(rclpy_node, lambda: vib.n > 10, 20.0)
        spin_for(rclpy_node, 3.0)  # warm-up: allocations settle
        rss = []
        cpu0, t0 = gb.cpu_seconds(), time.monotonic()
        samples0 = vib.samples
        end = t0 + SOAK_S
        while time.monotonic() < end:
            spin_for(rclpy_node, 5.0)
            rss.append(gb.rss_kib())
        wall = time.monotonic() - t0
        cpu = (gb.cpu_seconds() - cpu0) / wall
        received_s = (vib.samples - samples0) / 51200.0
        rtfs = []
        overruns = dropped = None
        for m in diag.msgs:
            vals, st = diag_values(m, ": timing")
            if vals and st.hardware_id == gb.fq_name and vals["real_time_factor"] != "n/a":
                rtfs.append(float(vals["real_time_factor"]))
                overruns, dropped = int(vals["overruns"]), int(vals["dropped_batches"])
        print(
            f"soak {wall:.1f} s: vibration {vib.n} batches, {received_s:.2f} s of data, mesh {mesh.n} batches, "
            f"gaps {len(vib.gaps)}/{len(mesh.gaps)}, node CPU {100 * cpu:.1f} % of one core, "
            f"RTF median {statistics.median(rtfs):.4f} min {min(rtfs):.4f}, overruns {overruns}, dropped {dropped}, "
            f"RSS kiB {rss}, stamp lag {vib.last_stamp_err * 1000:.1f} ms"
        )
        assert not vib.gaps, vib.gaps[:5]
        assert not mesh.gaps, mesh.gaps[:5]
        assert dropped == 0
        assert abs(received_s / wall - 1.0) < 0.03, f"received {received_s:.2f} s of data in {wall:.2f} s"
        assert statistics.median(rtfs) == pytest.approx(1.0, abs=0.02)
        # Flat memory: the last reading within 2 MiB + 5 % of the median of the first half.
        first = statistics.median(rss[: len(rss) // 2])
        assert rss[-1] <= first * 1.05 + 2048, rss
        assert 0.0 <= vib.last_stamp_err < 0.5
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]
