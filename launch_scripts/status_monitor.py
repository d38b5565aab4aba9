#!/usr/bin/env python3
"""Live one-line status of a running gearbox_twin node (a real rclpy subscriber).

Subscribes, relative to the namespace given by --ns (default: the root namespace):
  vibration      gearbox_twin_msgs/msg/VibrationBatch
  load_sharing   gearbox_twin_msgs/msg/LoadSharing
  diagnostics    diagnostic_msgs/msg/DiagnosticArray   (/diagnostics without --ns)
with QoS reliable, keep-last 10, and prints about once per second:
  RTF        real-time factor: the DiagnosticStatus value of key "real_time_factor"
  mesh       strongest spectral peak above --min-freq (1 kHz) of channel 0, from an FFT
             (Hann window, parabolic interpolation of the log magnitude) over the last
             --window (0.5) s of contiguous samples (at least 0.1 s after a gap)
  rms        RMS of channel 0 over the same window, in the channel's unit
  B_s B_s' B_r B_r'   the latest load-sharing system coefficients
  gaps       breaks in first_sample_index continuity (count, and samples missed)
The line is rewritten in place (carriage return) on a terminal, printed line by line otherwise.

Run it with the ROS venv's python, inside the node's private network namespace, e.g.
  launch_scripts/netns.sh 'target/release/gearbox_twin_node & sleep 2;
      .venv-ros/bin/python launch_scripts/status_monitor.py --duration 10; kill %1; wait'
Exit: 0 after --duration seconds if vibration data arrived, 1 if none arrived, 2 on bad
arguments, 130 on Ctrl-C.
"""

import argparse
import math
import sys
import time

import numpy as np


def peak_frequency(x, fs, fmin=1000.0):
    """Frequency [Hz] of the strongest spectral peak of x above fmin, or None.

    Hann window, real FFT, then a parabola through the log magnitudes of the peak bin and its
    two neighbours gives the fractional bin (accurate to a small fraction of fs/len(x)).
    """
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    if n < 16 or fs <= 0:
        return None
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n)))
    freqs = np.fft.rfftfreq(n, 1.0 / fs)
    candidates = np.nonzero((freqs > fmin) & (np.arange(freqs.size) < freqs.size - 1))[0]
    if candidates.size == 0:
        return None
    k = int(candidates[np.argmax(spectrum[candidates])])
    if spectrum[k] <= 0.0:
        return None
    a, b, c = np.log(np.maximum(spectrum[k - 1:k + 2], 1e-300))
    denom = a - 2.0 * b + c
    delta = 0.5 * (a - c) / denom if denom < 0.0 else 0.0
    return (k + float(np.clip(delta, -0.5, 0.5))) * fs / n


class SampleWindow:
    """The last `seconds` of contiguous samples of one channel, plus gap accounting."""

    def __init__(self, seconds):
        self.seconds = seconds
        self.fs = 0.0
        self.chunks = []
        self.count = 0
        self.next_index = None
        self.gaps = 0
        self.missed = 0
        self.resets = 0
        self.batches = 0
        self.unit = ""
        self.name = ""

    def add(self, fs, first_index, samples, unit="", name=""):
        self.batches += 1
        self.unit, self.name = unit, name
        if self.next_index is not None and first_index != self.next_index:
            if first_index > self.next_index:
                self.gaps += 1
                self.missed += first_index - self.next_index
            else:
                self.resets += 1  # the source restarted or was reset
            self.chunks, self.count = [], 0  # the window must stay contiguous
        if fs != self.fs:
            self.fs, self.chunks, self.count = fs, [], 0
        self.next_index = first_index + samples.size
        self.chunks.append(samples)
        self.count += samples.size
        keep = max(int(round(self.seconds * fs)), 1)
        while self.chunks and self.count - self.chunks[0].size >= keep:
            self.count -= self.chunks.pop(0).size

    def samples(self):
        keep = max(int(round(self.seconds * self.fs)), 1)
        if not self.chunks:
            return np.zeros(0)
        return np.concatenate(self.chunks)[-keep:]

    def enough(self, min_seconds):
        """True if the contiguous tail holds at least min(seconds, min_seconds) of samples."""
        return self.fs > 0 and self.count >= int(round(min(self.seconds, min_seconds) * self.fs))


def channel0(msg):
    """Channel 0 of a VibrationBatch as a numpy array (data is sample-major, interleaved)."""
    data = np.asarray(msg.data, dtype=np.float64)
    n_channels = len(msg.channel_names)
    if n_channels == 0 and msg.samples_per_channel:
        n_channels = data.size // msg.samples_per_channel
    if n_channels <= 0:
        return data[:0]
    return data[0::n_channels][: msg.samples_per_channel or None]


def fmt(value, spec, missing="--"):
    return missing if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, spec)


class StatusMonitor:
    def __init__(self, node, args):
        from diagnostic_msgs.msg import DiagnosticArray
        from gearbox_twin_msgs.msg import LoadSharing, VibrationBatch
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=10,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        self.node = node
        self.args = args
        self.window = SampleWindow(args.window)
        self.load = None
        self.rtf = None
        self.mesh = None
        self.start = time.monotonic()
        self.tty = sys.stdout.isatty()
        self.last_line = None
        self.subs = [
            node.create_subscription(VibrationBatch, "vibration", self.on_vibration, qos),
            node.create_subscription(LoadSharing, "load_sharing", self.on_load, qos),
            node.create_subscription(
                DiagnosticArray, args.diagnostics_topic, self.on_diagnostics, qos),
        ]
        self.topics = [s.topic_name for s in self.subs]

    def on_vibration(self, msg):
        unit = msg.units[0] if len(msg.units) else ""
        name = msg.channel_names[0] if len(msg.channel_names) else "ch0"
        self.window.add(float(msg.sample_rate_hz), int(msg.first_sample_index),
                        channel0(msg), unit, name)

    def on_load(self, msg):
        self.load = (msg.b_s, msg.b_s_prime, msg.b_r, msg.b_r_prime)

    def on_diagnostics(self, msg):
        for status in msg.status:
            for kv in status.values:
                if kv.key == "real_time_factor":
                    try:
                        self.rtf = float(kv.value)
                    except ValueError:
                        pass

    def status_line(self):
        w = self.window
        elapsed = time.monotonic() - self.start
        if w.batches == 0:
            return f"t={elapsed:4.0f}s  waiting for {self.topics[0]} ..."
        x = w.samples()
        # After a gap the window restarts; a partial window of >= 0.1 s is still used, and
        # until then the last estimate is shown.
        if w.enough(0.1):
            self.mesh = peak_frequency(x, w.fs, self.args.min_freq)
        mesh = self.mesh
        rms = float(np.sqrt(np.mean(x * x))) if x.size else None
        b = self.load or (None,) * 4
        return (
            f"t={elapsed:4.0f}s  RTF {fmt(self.rtf, '.3f')}  "
            f"mesh {fmt(mesh, '8.1f')} Hz  "
            f"rms[{w.name}] {fmt(rms, '.4g')} {w.unit}  "
            f"B_s {fmt(b[0], '.4f')} B_s' {fmt(b[1], '.4f')} "
            f"B_r {fmt(b[2], '.4f')} B_r' {fmt(b[3], '.4f')}  "
            f"gaps {w.gaps} ({w.missed} samples)"
            + (f" resets {w.resets}" if w.resets else "")
            + f"  batches {w.batches}"
        )

    def print_status(self, final=False):
        """Print the status line. The final one (at the end of the run) is skipped in a log
        (not a terminal) when it says what the last periodic one said."""
        line = self.status_line()
        if final and not self.tty and line == self.last_line:
            return
        self.last_line = line
        if self.tty:
            sys.stdout.write("\r" + line + "\x1b[K")
        else:
            sys.stdout.write(line + "\n")
        sys.stdout.flush()


def parse_args(argv):
    parser = argparse.ArgumentParser(
        description="Live status of a gearbox_twin node (run inside its network namespace).")
    parser.add_argument("--ns", default="", help="namespace of the topics (default: root)")
    parser.add_argument("--duration", type=float, default=None,
                        help="exit after S seconds (0 if vibration data arrived, else 1)")
    parser.add_argument("--window", type=float, default=0.5,
                        help="FFT / RMS window [s] (default 0.5)")
    parser.add_argument("--min-freq", type=float, default=1000.0,
                        help="report the strongest peak above this frequency [Hz] (default 1000)")
    parser.add_argument("--period", type=float, default=1.0,
                        help="status print period [s] (default 1)")
    parser.add_argument("--diagnostics-topic", default="diagnostics",
                        help="diagnostics topic, relative to --ns (default: diagnostics)")
    args = parser.parse_args(argv)
    if args.duration is not None and args.duration <= 0:
        parser.error("--duration must be > 0")
    if args.window <= 0 or args.period <= 0:
        parser.error("--window and --period must be > 0")
    ns = args.ns.strip()
    args.ns = "/" + ns.strip("/") if ns.strip("/") else "/"
    return args


def main(argv=None):
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])

    # rclpy's own SIGINT/SIGTERM handlers shut the context down: the loop below then ends.
    rclpy.init(args=argv)
    node = None
    interrupted = False
    try:
        node = rclpy.create_node("gearbox_twin_status_monitor", namespace=args.ns)
        monitor = StatusMonitor(node, args)
        print(f"status_monitor: listening on {', '.join(monitor.topics)}", file=sys.stderr)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        next_print = time.monotonic() + args.period
        while rclpy.ok():
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            timeout = next_print - now
            if deadline is not None:
                timeout = min(timeout, deadline - now)
            rclpy.spin_once(node, timeout_sec=max(timeout, 0.0))
            if time.monotonic() >= next_print:
                monitor.print_status()
                next_print += args.period
        else:
            interrupted = True  # the context was shut down (Ctrl-C, SIGTERM)
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if node is None:
        return 1
    monitor.print_status(final=True)
    if monitor.tty:
        sys.stdout.write("\n")
    if interrupted:
        return 130
    if monitor.window.batches == 0:
        print(f"status_monitor: no vibration data received on {monitor.topics[0]} "
              f"in {args.duration:g} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
