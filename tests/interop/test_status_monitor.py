"""launch_scripts/status_monitor.py against a small rclpy publisher (inside the namespace).

The publisher mimics the node: VibrationBatch at 51.2 kHz in batches of 512 (channel 0 =
3 sin(2 pi 7213.7 t) + 0.5 sin(2 pi 150 t) + 0.8 sin(2 pi 14427.4 t)), one deliberately
skipped batch (a gap of 512 samples, once the monitor is connected), LoadSharing at 10 Hz and a DiagnosticArray with
"real_time_factor" at 2 Hz, all under the namespace /twin.
"""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
MONITOR = os.path.join(REPO, "launch_scripts", "status_monitor.py")
sys.path.insert(0, os.path.dirname(MONITOR))

import status_monitor  # noqa: E402  (pure numpy at import time)

FS = 51200.0
BATCH = 512
F_MESH = 7213.7


def test_peak_frequency_is_accurate_between_bins():
    n = int(FS * 0.5)
    t = np.arange(n) / FS
    x = 3 * np.sin(2 * np.pi * F_MESH * t + 0.3) + 0.5 * np.sin(2 * np.pi * 150 * t)
    x += 0.1 * np.random.default_rng(1).standard_normal(n)
    assert status_monitor.peak_frequency(x, FS) == pytest.approx(F_MESH, abs=0.1)
    # the 150 Hz line is stronger than nothing, but only peaks above fmin count
    assert status_monitor.peak_frequency(x, FS, fmin=8000.0) != pytest.approx(F_MESH, abs=1)
    assert status_monitor.peak_frequency(x, FS, fmin=FS) is None


def test_sample_window_counts_gaps():
    w = status_monitor.SampleWindow(0.01)
    w.add(FS, 0, np.zeros(BATCH))
    w.add(FS, BATCH, np.zeros(BATCH))
    w.add(FS, 3 * BATCH, np.zeros(BATCH))  # one batch missing
    assert (w.gaps, w.missed, w.resets) == (1, BATCH, 0)
    w.add(FS, 0, np.zeros(BATCH))  # restart
    assert w.resets == 1
    assert w.samples().size == BATCH


def test_final_status_line_is_not_repeated_in_a_log(capsys):
    """In a log (not a terminal) the status line printed at the end of the run is skipped when
    the last periodic line said the same; a changed one is printed."""

    class Lines:
        tty = False
        last_line = None
        text = "rtf 1.000"

        def status_line(self):
            return self.text

    m = Lines()
    status_monitor.StatusMonitor.print_status(m)
    status_monitor.StatusMonitor.print_status(m, final=True)
    assert capsys.readouterr().out == "rtf 1.000\n"
    m.text = "rtf 0.999"
    status_monitor.StatusMonitor.print_status(m, final=True)
    assert capsys.readouterr().out == "rtf 0.999\n"


class FakeTwin:
    """A publisher thread with its own rclpy context."""

    def __init__(self, ns="twin"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fake_gearbox_twin", namespace=ns, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        from gearbox_twin_msgs.msg import LoadSharing, VibrationBatch
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        vib = self.node.create_publisher(VibrationBatch, "vibration", qos)
        load = self.node.create_publisher(LoadSharing, "load_sharing", qos)
        diag = self.node.create_publisher(DiagnosticArray, "diagnostics", qos)
        index, batch_no, start = 0, 0, time.monotonic()
        matched_at = None  # batch number when the monitor's subscription matched
        k = np.arange(BATCH)
        while not self.stop.is_set():
            t = (index + k) / FS
            ch0 = (3 * np.sin(2 * np.pi * F_MESH * t) + 0.5 * np.sin(2 * np.pi * 150 * t)
                   + 0.8 * np.sin(2 * np.pi * 2 * F_MESH * t))
            ch1 = 0.5 * ch0
            msg = VibrationBatch()
            msg.header.frame_id = "gearbox"
            msg.sample_rate_hz = FS
            msg.first_sample_index = index
            msg.samples_per_channel = BATCH
            msg.channel_names = ["housing_acc_radial_0deg", "housing_acc_radial_90deg"]
            msg.frame_ids = ["housing_0deg", "housing_90deg"]
            msg.units = ["m/s^2", "m/s^2"]
            msg.data = np.column_stack([ch0, ch1]).ravel().tolist()
            if matched_at is None and vib.get_subscription_count() > 0:
                matched_at = batch_no
            # 30 batches after the monitor connected, one batch is "lost": a gap of BATCH samples
            if matched_at is None or batch_no != matched_at + 30:
                vib.publish(msg)
            if batch_no % 10 == 0:
                ls = LoadSharing()
                ls.window_s = 0.1
                ls.b_s, ls.b_s_prime, ls.b_r, ls.b_r_prime = 1.0123, 1.0111, 1.0089, 1.0077
                load.publish(ls)
            if batch_no % 50 == 0:
                status = DiagnosticStatus(name="gearbox_twin: simulation", hardware_id="sim")
                status.values = [KeyValue(key="real_time_factor", value="0.987")]
                diag.publish(DiagnosticArray(status=[status]))
            index += BATCH
            batch_no += 1
            # real time: one batch every BATCH / FS seconds
            delay = start + batch_no * BATCH / FS - time.monotonic()
            self.executor.spin_once(timeout_sec=max(delay, 0.0))

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        import rclpy

        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_monitor(*args, timeout=30):
    return subprocess.run(
        [sys.executable, MONITOR, *args], capture_output=True, text=True, timeout=timeout,
    )


def test_monitor_reports_live_status(ros_venv, private_netns):
    with FakeTwin("twin"):
        result = run_monitor("--ns", "twin", "--duration", "4")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) >= 3, result.stdout  # about one line per second, plus the final one
    last = lines[-1]
    mesh = float(last.split("mesh", 1)[1].split("Hz", 1)[0])
    assert mesh == pytest.approx(F_MESH, abs=1.0), last
    assert "RTF 0.987" in last
    assert "B_s 1.0123 B_s' 1.0111 B_r 1.0089 B_r' 1.0077" in last
    # one batch is dropped on purpose; a heavily loaded machine may lose more (keep-last 10)
    gaps = last.split("gaps ", 1)[1]
    n_gaps, missed = int(gaps.split()[0]), int(gaps.split("(", 1)[1].split()[0])
    assert n_gaps >= 1 and missed >= BATCH and missed % BATCH == 0, last
    rms = float(last.split("rms[housing_acc_radial_0deg]", 1)[1].split()[0])
    expected_rms = np.sqrt((3**2 + 0.5**2 + 0.8**2) / 2)
    assert rms == pytest.approx(expected_rms, rel=0.02), last
    assert "/twin/vibration" in result.stderr


def test_monitor_fails_without_vibration_data(ros_venv, private_netns):
    result = run_monitor("--ns", "nobody_here", "--duration", "1.5")
    assert result.returncode == 1
    assert "no vibration data received on /nobody_here/vibration" in result.stderr
