"""Helpers of the gearbox_twin_node interop tests: start the node, collect its messages.

Every wait here is bounded. The node binary is $GEARBOX_TWIN_NODE_BIN, else
<repo>/target/release/gearbox_twin_node (tests/interop/run.sh builds it), else the debug one.
"""

import os
import signal
import subprocess
import time
import uuid

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CONFIG = os.path.join(REPO, "config", "gearbox_twin_node.yaml")

# Geometry of the embedded default (docs: ../shared/reference/facts.md section 1).
Z_SUN = 48
Z_RING = 122
N_PLANETS = 5
R_BASE_RING_M = 0.2079
BETA_B_DEG = 18.4203
RATED_TORQUE_N_M = 9840.0
SPEED_9000_RPM = 9000.0 * 2.0 * 3.141592653589793 / 60.0  # 942.48 rad/s


def node_binary():
    env = os.environ.get("GEARBOX_TWIN_NODE_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
        path = os.path.join(target, profile, "gearbox_twin_node")
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(
        "gearbox_twin_node not built: cargo build --release --bin gearbox_twin_node "
        "(tests/interop/run.sh does it) or set GEARBOX_TWIN_NODE_BIN"
    )


def unique_ns(prefix="t"):
    return f"/{prefix}_{uuid.uuid4().hex[:8]}"


class NodeProcess:
    """The node as a child process; stderr goes to a log file that tests can read."""

    def __init__(self, namespace, extra_args=(), env=None, params_file=CONFIG, name=None, log_dir=None):
        self.namespace = namespace
        self.name = name or "gearbox_twin"
        args = [node_binary(), "--ros-args", "-r", f"__ns:={namespace}"]
        if name:
            args += ["-r", f"__node:={name}"]
        if params_file:
            args += ["--params-file", params_file]
        args += list(extra_args)
        log_dir = log_dir or os.environ.get("GEARBOX_TWIN_TEST_LOG_DIR", "/tmp")
        self.log_path = os.path.join(log_dir, f"gearbox_twin_node{namespace.replace('/', '_')}.log")
        self.log_file = open(self.log_path, "wb")
        full_env = dict(os.environ)
        full_env.update(env or {})
        self.proc = subprocess.Popen(args, stdout=self.log_file, stderr=subprocess.STDOUT, env=full_env)

    def topic(self, rel):
        return f"{self.namespace}/{rel}" if self.namespace != "/" else f"/{rel}"

    @property
    def fq_name(self):
        return f"{self.namespace}/{self.name}"

    def log_text(self):
        if not self.log_file.closed:
            self.log_file.flush()
        with open(self.log_path, "rb") as f:
            return f.read().decode("utf-8", "replace")

    def rss_kib(self):
        with open(f"/proc/{self.proc.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        return None

    def cpu_seconds(self):
        with open(f"/proc/{self.proc.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        ticks = os.sysconf("SC_CLK_TCK")
        return (int(fields[11]) + int(fields[12])) / ticks

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send `sig`, wait (bounded), return the exit code (kills on timeout)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        if not self.log_file.closed:
            self.log_file.close()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


_EXECUTORS = {}


def executor_for(node):
    """A single-threaded executor in the node's own context (cached per node)."""
    import rclpy

    ex = _EXECUTORS.get(id(node))
    if ex is None or ex[0] is not node:
        e = rclpy.executors.SingleThreadedExecutor(context=node.context)
        e.add_node(node)
        ex = (node, e)
        _EXECUTORS[id(node)] = ex
    return ex[1]


def spin_until(node, predicate, timeout, executor=None):
    """Spin `node` until predicate() is true or `timeout` s pass; returns predicate()."""
    executor = executor or executor_for(node)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def spin_for(node, seconds, executor=None):
    spin_until(node, lambda: False, seconds, executor)


def reliable_qos(depth=50):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class Collector:
    """Subscribe to a topic and keep (receive wall time, message) pairs."""

    def __init__(self, node, msg_type, topic, qos=None, raw=False, keep=None):
        self.items = []
        # system-clock arrival time of each item (realtime stamps are system-clock time)
        self.wall_times = []
        self.keep = keep
        self.sub = node.create_subscription(msg_type, topic, self._cb, qos or reliable_qos(), raw=raw)

    def _cb(self, msg):
        self.items.append((time.monotonic(), msg))
        self.wall_times.append(time.time())
        if self.keep and len(self.items) > self.keep:
            del self.items[: len(self.items) - self.keep]
            del self.wall_times[: len(self.wall_times) - self.keep]

    @property
    def msgs(self):
        return [m for _, m in self.items]

    def clear(self):
        self.items.clear()
        self.wall_times.clear()


def wait_for_node(node, ns, name="gearbox_twin", timeout=20.0):
    def seen():
        return (name, ns) in node.get_node_names_and_namespaces()

    return spin_until(node, seen, timeout)


def publish_for(node, pub, msg, seconds, rate_hz=20.0):
    """Publish `msg` repeatedly (so late matching does not lose it) while spinning."""
    end = time.monotonic() + seconds
    period = 1.0 / rate_hz
    while time.monotonic() < end:
        pub.publish(msg)
        spin_for(node, period)


def float64(value):
    from std_msgs.msg import Float64

    m = Float64()
    m.data = float(value)
    return m


def diag_values(diag_array, suffix):
    """key -> value of the status whose name ends with `suffix` (None if absent)."""
    for s in diag_array.status:
        if s.name.endswith(suffix):
            return {kv.key: kv.value for kv in s.values}, s
    return None, None


def level_of(status):
    """DiagnosticStatus.level as int (rclpy gives the `byte` field as bytes)."""
    lv = status.level
    return lv if isinstance(lv, int) else lv[0]


def spectrum(vibration_msgs, channel=0):
    """(freqs, magnitude) of one channel over consecutive batches, Hann-windowed."""
    import numpy as np

    nch = len(vibration_msgs[0].channel_names)
    x = np.concatenate([np.asarray(m.data, dtype=float).reshape(-1, nch)[:, channel] for m in vibration_msgs])
    x = x - x.mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return np.fft.rfftfreq(len(x), 1.0 / vibration_msgs[0].sample_rate_hz), spec


def mesh_frequency_hz(vibration_msgs, channel=0, band=None):
    """Frequency of the largest spectral peak of one channel over consecutive batches
    (within `band` = (f_lo, f_hi) when given)."""
    import numpy as np

    data = []
    fs = None
    for m in vibration_msgs:
        nch = len(m.channel_names)
        arr = np.asarray(m.data, dtype=float).reshape(-1, nch)
        data.append(arr[:, channel])
        fs = m.sample_rate_hz
    x = np.concatenate(data)
    x = x - x.mean()
    w = np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x * w))
    freqs = np.fft.rfftfreq(len(x), 1.0 / fs)
    spec[freqs < 50.0] = 0.0
    if band is not None:
        spec[(freqs < band[0]) | (freqs > band[1])] = 0.0
    k = int(np.argmax(spec))
    return float(freqs[k]), fs / len(x), len(x)


class Rig:
    """A node under test and one rclpy probe node in a context of its own."""

    gb: NodeProcess

    def input_publishers(self, depth=10):
        """`speed` and `torque` publishers on the node's inputs (create them before the node
        is awaited, so that discovery has matched both sides by the first publication)."""
        from std_msgs.msg import Float64

        self.speed = self.node.create_publisher(Float64, self.gb.topic("input_speed"), reliable_qos(depth))
        self.torque = self.node.create_publisher(Float64, self.gb.topic("load_torque"), reliable_qos(depth))

    def wait_inputs_matched(self, timeout=15.0):
        """Wait (bounded) until the node's input subscriptions match the input publishers."""
        matched = spin_until(
            self.node,
            lambda: self.speed.get_subscription_count() > 0 and self.torque.get_subscription_count() > 0,
            timeout,
        )
        assert matched, "the node's input subscriptions were not matched"


def node_rig(prefix, probe_name, endpoints=None, extra_args=()):
    """Generator behind the module fixtures `rig`: starts a node in a fresh namespace
    `/<prefix>_<id>` and an rclpy probe node, waits (bounded) until the probe sees the node,
    yields the `Rig` once, then tears both down and asserts that the node exited cleanly.
    `endpoints(rig)`, if given, creates the fixture's publishers, subscriptions and clients
    before the wait, so that discovery matches them meanwhile. A fixture yields the rig:
    `for r in node_rig("phys", "physics_probe", endpoints): r.wait_inputs_matched(); yield r`."""
    import rclpy

    ns = unique_ns(prefix)
    gb = NodeProcess(ns, extra_args=extra_args)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(probe_name, context=ctx)
    r = Rig()
    r.gb, r.node, r.ns = gb, node, ns
    try:
        if endpoints:
            endpoints(r)
        assert wait_for_node(node, ns), gb.log_text()[-2000:]
        yield r
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        rc = gb.stop()
    assert rc == 0, gb.log_text()[-3000:]
