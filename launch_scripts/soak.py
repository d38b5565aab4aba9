#!/usr/bin/env python3
"""soak.py - a long soak of one running gearbox_twin_node (issue 17): a subscriber on every
topic the node publishes, a parameter change every 10 s, and at the end one JSON line with
what was received: batches and sample gaps of the vibration and mesh-force streams, non-finite
values in any floating-point field of any message, the node's RSS over time (/proc), its CPU,
the real-time factor and the slips, overruns and dropped batches of /diagnostics, and the
parameter sets that failed. Exit status 0 when the soak passed (no gap, no non-finite value,
no dropped batch, no failed set, RSS flat: the last reading within 2 MiB + 5 % of the median of
the first five minutes), 1 otherwise.

Run inside the node's network namespace with the venv's python; launch_scripts/soak.sh does
all of it:
  launch_scripts/soak.sh --duration 1800
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def non_finite(msg):
    """Number of non-finite values in the float fields of `msg`, nested messages included."""
    n = 0
    for name, typ in msg.get_fields_and_field_types().items():
        v = getattr(msg, name)
        if typ in ("double", "float"):
            n += 0 if math.isfinite(v) else 1
        elif typ.startswith("sequence<double") or typ.startswith("sequence<float") or typ.startswith("double[") or typ.startswith("float["):
            a = np.asarray(v, dtype=float)
            n += int(a.size - np.count_nonzero(np.isfinite(a)))
        elif typ.startswith("sequence<") and hasattr(v, "__iter__"):
            for item in v:
                if hasattr(item, "get_fields_and_field_types"):
                    n += non_finite(item)
        elif hasattr(v, "get_fields_and_field_types"):
            n += non_finite(v)
    return n


class Stream:
    """Counts the messages of one topic, their non-finite values, and (for batches) the gaps
    in first_sample_index."""

    def __init__(self, node, msg_type, topic, count_attr=None, qos=None):
        self.topic, self.count_attr = topic, count_attr
        self.n = self.bad = 0
        self.gaps, self.next = [], None
        node.create_subscription(msg_type, topic, self._cb, qos or 200)

    def _cb(self, m):
        self.n += 1
        self.bad += non_finite(m)
        if self.count_attr:
            count = getattr(m, self.count_attr)
            if self.next is not None and m.first_sample_index != self.next:
                self.gaps.append((self.next, m.first_sample_index))
            self.next = m.first_sample_index + count


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ns", required=True, help="the node's namespace, e.g. /soak")
    ap.add_argument("--pid", type=int, required=True, help="the node's process id")
    ap.add_argument("--duration", type=float, default=1800.0, help="soak length [s]")
    ap.add_argument("--param-period", type=float, default=10.0, help="seconds between parameter sets")
    args = ap.parse_args()

    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import (ConditionFeatures, Energies, FaultState, LoadSharing,
                                       MeshForceBatch, VibrationBatch)
    from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("gearbox_twin_soak")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ns = args.ns.rstrip("/")
    fq = f"{ns}/gearbox_twin"
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
    streams = [
        Stream(node, VibrationBatch, f"{ns}/vibration", "samples_per_channel"),
        Stream(node, MeshForceBatch, f"{ns}/mesh_forces", "samples_per_mesh"),
        Stream(node, LoadSharing, f"{ns}/load_sharing"),
        Stream(node, Energies, f"{ns}/energies"),
        Stream(node, JointState, f"{ns}/joint_states"),
        Stream(node, FaultState, f"{ns}/fault_state", qos=latched),
        Stream(node, ConditionFeatures, f"{ns}/features"),
        Stream(node, DiagnosticArray, "/diagnostics"),
        Stream(node, Log, "/rosout"),
        Stream(node, ParameterEvent, "/parameter_events"),
    ]
    timing = {}

    def on_diag(m):
        for st in m.status:
            if st.hardware_id == fq and st.name.endswith(": timing"):
                timing.update({kv.key: kv.value for kv in st.values})
                if timing.get("real_time_factor", "n/a") != "n/a":
                    timing.setdefault("_rtf", []).append(float(timing["real_time_factor"]))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
    setp = node.create_client(SetParameters, f"{fq}/set_parameters")

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))

    def set_param(name, value):
        req = SetParameters.Request()
        p = Parameter()
        p.name = name
        p.value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        req.parameters = [p]
        fut = setp.call_async(req)
        end = time.monotonic() + 10.0
        while not fut.done() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        if not fut.done():
            return "no answer in 10 s"
        r = fut.result().results[0]
        return None if r.successful else r.reason

    if not setp.wait_for_service(timeout_sec=30.0):
        print(json.dumps({"error": f"{fq}/set_parameters not available"}))
        return 1
    # warm-up: discovery matched, allocations settled
    spin_for(10.0)
    vib, mesh = streams[0], streams[1]
    n0 = vib.n
    t0, cpu0 = time.monotonic(), cpu_s(args.pid)
    rss = [(0.0, rss_kib(args.pid))]
    sets = failed = 0
    failures = []
    # alternate the load (an engine change: new model, budget trial) and a node setting
    changes = [("gearbox.operating.load_torque_n_m", 9840.0), ("publish.energy_rate_hz", 20.0),
               ("gearbox.operating.load_torque_n_m", 7000.0), ("publish.energy_rate_hz", 10.0)]
    end = t0 + args.duration
    while time.monotonic() < end:
        spin_for(min(args.param_period, max(0.0, end - time.monotonic())))
        name, value = changes[sets % len(changes)]
        err = set_param(name, value)
        sets += 1
        if err:
            failed += 1
            failures.append(f"{name} = {value}: {err}")
        rss.append((round(time.monotonic() - t0, 1), rss_kib(args.pid)))
    wall = time.monotonic() - t0
    cpu = (cpu_s(args.pid) - cpu0) / wall
    first = [k for (t, k) in rss if t <= 300.0]
    rss_ok = rss[-1][1] <= statistics.median(first) * 1.05 + 2048
    rtf = timing.get("_rtf", [])
    result = {
        "duration_s": round(wall, 1),
        "topics": {s.topic: {"messages": s.n, "non_finite": s.bad, "gaps": len(s.gaps)} for s in streams},
        "vibration_batches_in_window": vib.n - n0,
        "gaps_first": (vib.gaps + mesh.gaps)[:5],
        "parameter_sets": sets,
        "parameter_sets_failed": failed,
        "failures": failures[:5],
        "cpu_percent_of_one_core": round(100 * cpu, 1),
        "rtf_median": round(statistics.median(rtf), 4) if rtf else None,
        "rtf_min": round(min(rtf), 4) if rtf else None,
        "slips": timing.get("slips"),
        "overruns": timing.get("overruns"),
        "dropped_batches": timing.get("dropped_batches"),
        "rss_kib_first_5min_median": statistics.median(first),
        "rss_kib_last": rss[-1][1],
        "rss_kib_max": max(k for _, k in rss),
        "rss_kib_every_minute": [k for (t, k) in rss[:: max(1, int(60 / args.param_period))]],
    }
    ok = (
        all(s.bad == 0 for s in streams)
        and not vib.gaps
        and not mesh.gaps
        and all(s.n > 0 for s in streams)
        and failed == 0
        and str(timing.get("dropped_batches", "0")) == "0"
        and rss_ok
    )
    result["passed"] = ok
    print(json.dumps(result))
    node.destroy_node()
    rclpy.shutdown()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
