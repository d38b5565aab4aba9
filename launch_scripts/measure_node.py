#!/usr/bin/env python3
"""measure_node.py - performance of running gearbox_twin_node(s), read from /diagnostics and
/proc: CPU % of one core per node process, real-time factor, lag, overruns, slips, dropped
batches, and vibration sample gaps, over a measurement window after a warm-up.

Run inside the same network namespace as the nodes, with the venv's python, e.g.
  launch_scripts/netns.sh 'target/release/gearbox_twin_node --ros-args -r __ns:=/gb1 & sleep 2;
      .venv-ros/bin/python launch_scripts/measure_node.py --ns /gb1 --pid $! --duration 300; kill -INT %1; wait'
Several nodes: repeat --ns/--pid pairs in the same order. Prints one JSON line per node.
"""

import argparse
import json
import os
import statistics
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from gearbox_twin_msgs.msg import VibrationBatch


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def steal_s():
    """Time the hypervisor ran something else while this VM's CPUs wanted to run [s], all CPUs."""
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ns", action="append", required=True)
    ap.add_argument("--pid", action="append", type=int, required=True)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--warmup", type=float, default=10.0)
    ap.add_argument(
        "--diagnostics-only",
        action="store_true",
        help="subscribe to /diagnostics only (no vibration: the receiver's own load is then negligible; no gap or delivery figures)",
    )
    a = ap.parse_args()
    if len(a.ns) != len(a.pid):
        ap.error("give one --pid per --ns")
    rclpy.init()
    node = rclpy.create_node("gearbox_twin_measure")
    st = {ns: {"diag": [], "gaps": 0, "next": None, "samples": 0, "delays": []} for ns in a.ns}

    def diag_cb(m):
        for s in m.status:
            for ns in a.ns:
                if s.hardware_id == f"{ns}/gearbox_twin" and s.name.endswith(": timing"):
                    st[ns]["diag"].append((time.monotonic(), {kv.key: kv.value for kv in s.values}))

    def vib_cb(ns):
        def cb(m):
            d = st[ns]
            if d["next"] is not None and m.first_sample_index != d["next"]:
                d["gaps"] += 1
            d["next"] = m.first_sample_index + m.samples_per_channel
            d["samples"] += m.samples_per_channel
            # delivery delay: arrival (system clock, as the realtime stamps) after the end of
            # the batch's data
            end = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 + m.samples_per_channel / m.sample_rate_hz
            d["delays"].append((time.monotonic(), time.time() - end))
        return cb

    node.create_subscription(DiagnosticArray, "/diagnostics", diag_cb, 50)
    for ns in a.ns:
        if not a.diagnostics_only:
            node.create_subscription(VibrationBatch, f"{ns}/vibration", vib_cb(ns), 50)
    end_warm = time.monotonic() + a.warmup
    while time.monotonic() < end_warm:
        rclpy.spin_once(node, timeout_sec=0.05)
    t0 = time.monotonic()
    steal0 = steal_s()
    c0 = {ns: cpu_s(pid) for ns, pid in zip(a.ns, a.pid)}
    base = {ns: (st[ns]["diag"][-1][1] if st[ns]["diag"] else None) for ns in a.ns}
    s0 = {ns: st[ns]["samples"] for ns in a.ns}
    g0 = {ns: st[ns]["gaps"] for ns in a.ns}
    while time.monotonic() < t0 + a.duration:
        rclpy.spin_once(node, timeout_sec=0.05)
    wall = time.monotonic() - t0
    keys = ["max_lag_s", "max_chunk_compute_s", "max_wake_late_s", "max_runqueue_wait_s", "max_release_delay_s"]
    ok = True
    for ns, pid in zip(a.ns, a.pid):
        d = st[ns]
        window = [v for t, v in d["diag"] if t >= t0]
        rtf = [float(v["real_time_factor"]) for v in window if v["real_time_factor"] != "n/a"]
        last, b = (window[-1] if window else {}), base[ns] or {}
        delta = lambda k: int(last.get(k, 0)) - int(b.get(k, 0))
        out = {
            "ns": ns,
            "wall_s": round(wall, 1),
            "cpu_percent_of_one_core": round(100 * (cpu_s(pid) - c0[ns]) / wall, 1),
            "rtf_median": round(statistics.median(rtf), 4) if rtf else None,
            "rtf_min": round(min(rtf), 4) if rtf else None,
            "data_rate_vs_wall": round((d["samples"] - s0[ns]) / 51200.0 / wall, 4),
            "max_lag_s": max((float(v["max_lag_s"]) for v in window), default=None),
            "overruns_in_window": delta("overruns"),
            "slips_in_window": delta("slips"),
            "dropped_in_window": delta("dropped_batches"),
            "overruns_total": int(last.get("overruns", 0)),
            "sample_gaps_in_window": d["gaps"] - g0[ns],
            "max_delivery_delay_s": round(max((x for t, x in d["delays"] if t >= t0), default=float("nan")), 4),
            "delivery_delays_over_20ms": sum(1 for t, x in d["delays"] if t >= t0 and x > 0.02),
            # the diagnostics seconds with the largest lag, with what the physics thread saw
            "machine_steal_s_in_window": round(steal_s() - steal0, 2),
            "load_average": os.getloadavg(),
            "worst_seconds": [
                {k: v.get(k) for k in keys}
                for v in sorted(window, key=lambda v: -float(v.get("max_lag_s", 0)))[:3]
            ],
        }
        ok = ok and out["sample_gaps_in_window"] == 0
        print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
