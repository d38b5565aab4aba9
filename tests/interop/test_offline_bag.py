"""An offline bag (`gearbox_twin run --out DIR` writes DIR/bag/, rosbag2 with MCAP storage)
reads back with rosbags exactly like a recording of the live node: the message counts agree
with metadata.yaml, every message decodes with the types registered from msg/msg/*.msg, and
the values agree with the engine (summary.json of the same run) and with physics.

No DDS is opened here (rosbags only), but tests/interop/run.sh runs it with the others.
"""

import json
import math
import os
import subprocess

import pytest

from node_helpers import REPO, SPEED_9000_RPM, Z_SUN

TOPICS = {
    "/vibration": "gearbox_twin_msgs/msg/VibrationBatch",
    "/mesh_forces": "gearbox_twin_msgs/msg/MeshForceBatch",
    "/bearing_forces": "gearbox_twin_msgs/msg/BearingForceBatch",
    "/load_sharing": "gearbox_twin_msgs/msg/LoadSharing",
    "/energies": "gearbox_twin_msgs/msg/Energies",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/features": "gearbox_twin_msgs/msg/ConditionFeatures",
    "/fault_state": "gearbox_twin_msgs/msg/FaultState",
}
DURATION_S = 0.5
SETTLE_S = 0.02  # gearbox_twin run's default --settle


def cli_binary():
    env = os.environ.get("GEARBOX_TWIN_CLI_BIN")
    if env:
        return env
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target"))
    for profile in ("release", "debug"):
        path = os.path.join(target, profile, "gearbox_twin")
        if os.path.isfile(path):
            return path
    raise FileNotFoundError("gearbox_twin not built: cargo build --release --bin gearbox_twin")


def msg_texts():
    msg_dir = os.path.join(REPO, "msg", "msg")
    out = {}
    for f in sorted(os.listdir(msg_dir)):
        with open(os.path.join(msg_dir, f)) as fh:
            out[f"gearbox_twin_msgs/msg/{f[:-4]}"] = fh.read()
    return out


def typestore_with_msgs():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    add = {}
    for name, text in msg_texts().items():
        add.update(get_types_from_msg(text, name))
    ts.register(add)
    return ts


@pytest.fixture(scope="module")
def offline_run(ros_venv, tmp_path_factory):
    out = tmp_path_factory.mktemp("offline_run")
    proc = subprocess.run(
        [cli_binary(), "run", "--duration", str(DURATION_S), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    with open(out / "summary.json") as fh:
        summary = json.load(fh)
    return out, summary


@pytest.fixture(scope="module")
def decoded(offline_run):
    """{topic: [(log_time_ns, msg)]} read with AnyReader and the msg/ typestore."""
    from rosbags.highlevel import AnyReader

    out, _ = offline_run
    ts = typestore_with_msgs()
    by_topic = {t: [] for t in TOPICS}
    with AnyReader([out / "bag"], default_typestore=ts) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == set(TOPICS)
        for topic, ty in TOPICS.items():
            assert conns[topic].msgtype == ty
        for conn, t, raw in reader.messages():
            by_topic[conn.topic].append((t, ts.deserialize_cdr(raw, conn.msgtype)))
        defs = {c.topic: c.msgdef for c in reader.connections}
    return by_topic, defs


def test_counts_match_metadata_yaml(offline_run, decoded):
    from ruamel.yaml import YAML

    out, summary = offline_run
    by_topic, _ = decoded
    with open(out / "bag" / "metadata.yaml") as fh:
        info = YAML(typ="safe").load(fh)["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {t: len(v) for t, v in by_topic.items()}
    assert info["message_count"] == sum(counts.values())
    assert info["files"][0]["message_count"] == info["message_count"]
    assert info["relative_file_paths"] == [f["path"] for f in info["files"]]
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        assert md["serialization_format"] == "cdr"
        assert md["type"] == TOPICS[md["name"]]
        qos = md["offered_qos_profiles"]
        assert len(qos) == 1 and qos[0]["reliability"] == "reliable"
    times = [t for v in by_topic.values() for t, _ in v]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)
    # The node's batching: 20 ms vibration and mesh-force batches, 10 Hz energies, 50 Hz joint
    # states, one load-sharing message per full 0.1 s window.
    assert counts["/vibration"] == round(DURATION_S / 0.02)
    # 5120 Hz mesh forces in batches of round(0.02 * 5120) = 102 samples, the last partial
    assert counts["/mesh_forces"] == math.ceil(DURATION_S * 5120 / round(0.02 * 5120))
    # bearing loads in the mesh forces' batches
    assert counts["/bearing_forces"] == counts["/mesh_forces"]
    assert counts["/energies"] == round(DURATION_S * 10)
    assert counts["/joint_states"] == round(DURATION_S * 50)
    window = summary["load_sharing"]["window_s"]
    assert counts["/load_sharing"] == int(DURATION_S / window + 1e-9)
    assert summary["bag"]["message_count"] == info["message_count"]


def test_schemas_carry_the_msg_definitions(decoded):
    _, defs = decoded
    texts = msg_texts()
    for topic, ty in TOPICS.items():
        d = defs[topic]
        text = d.data if hasattr(d, "data") else d[1]
        if ty in texts:
            assert text.startswith(texts[ty].rstrip()), topic
        assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text


def test_batches_are_contiguous_finite_and_stamped_in_sim_time(decoded):
    import numpy as np

    by_topic, _ = decoded
    for topic, n_field, names in (
        ("/vibration", "samples_per_channel", "channel_names"),
        ("/mesh_forces", "samples_per_mesh", "mesh_names"),
        ("/bearing_forces", "samples_per_row", "row_names"),
    ):
        msgs = [m for _, m in by_topic[topic]]
        nxt = None
        for m in msgs:
            n = getattr(m, n_field)
            width = len(getattr(m, names))
            if nxt is not None:
                assert m.first_sample_index == nxt, f"{topic}: gap"
            nxt = m.first_sample_index + n
            # stamp of the first sample = its index / rate (simulated time, epoch 0)
            stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            assert abs(stamp - m.first_sample_index / m.sample_rate_hz) < 1e-8
            arrays = {
                "/vibration": lambda: [m.data],
                "/mesh_forces": lambda: [m.force_n, m.deflection_m],
                "/bearing_forces": lambda: [m.load],
            }[topic]()
            for a in arrays:
                a = np.asarray(a)
                assert a.size == n * width
                assert np.all(np.isfinite(a))
        total = sum(getattr(m, n_field) for m in msgs) / msgs[0].sample_rate_hz
        assert abs(total - DURATION_S) < 1e-9, topic
    for _, e in by_topic["/energies"]:
        for a in (e.kinetic_energy_j, e.support_strain_energy_j, e.mesh_strain_energy_j):
            assert np.all(np.isfinite(a)) and np.all(np.asarray(a) >= 0.0)
    for _, ls in by_topic["/load_sharing"]:
        # Eq. 28: 1 <= B <= N (N = 5 planets)
        for b in (ls.b_s, ls.b_s_prime, ls.b_r, ls.b_r_prime):
            assert 1.0 - 1e-9 <= b <= len(ls.planet_names) + 1e-9


def test_mesh_frequency_is_z_sun_times_sun_frequency(decoded):
    """Star gearbox (carrier held): f_m = Z_s f_s = 48 * 150 Hz = 7200 Hz, in the 51.2 kHz
    vibration; the 5.12 kHz mesh-force samples are decimated without an anti-alias filter,
    so there the mesh line appears at its alias |7200 - 5120| = 2080 Hz."""
    import numpy as np

    by_topic, _ = decoded
    f_s = SPEED_9000_RPM / (2 * np.pi)
    f_m = Z_SUN * f_s

    def peak(x, fs, lo, hi):
        x = np.asarray(x, dtype=float) - np.mean(x)
        spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
        f = np.fft.rfftfreq(len(x), 1.0 / fs)
        band = (f > lo) & (f < hi)
        return f[band][np.argmax(spec[band])], fs / len(x)

    vib = [m for _, m in by_topic["/vibration"]]
    nch = len(vib[0].channel_names)
    x = np.concatenate([np.asarray(m.data).reshape(-1, nch)[:, 0] for m in vib])
    f, res = peak(x, vib[0].sample_rate_hz, 0.5 * f_m, 1.5 * f_m)
    assert abs(f - f_m) <= res, (f, f_m)

    mf = [m for _, m in by_topic["/mesh_forces"]]
    nm = len(mf[0].mesh_names)
    k = mf[0].mesh_names.index("sun_planet1_left")
    x = np.concatenate([np.asarray(m.force_n).reshape(-1, nm)[:, k] for m in mf])
    fs = mf[0].sample_rate_hz
    alias = abs(f_m - round(f_m / fs) * fs)
    f, res = peak(x, fs, 50.0, fs / 2)
    assert abs(f - alias) <= res, (f, alias)


def means_after_settle(items, names_field, values_field):
    """The mean of every column of a batched topic's (stamp, message) items over the samples
    after the settle, by column name."""
    import numpy as np

    msgs = [m for _, m in items]
    names = list(getattr(msgs[0], names_field))
    rate = msgs[0].sample_rate_hz
    rows = []
    for m in msgs:
        arr = np.asarray(getattr(m, values_field)).reshape(-1, len(names))
        idx = m.first_sample_index + np.arange(arr.shape[0])
        rows.append(arr[idx / rate > SETTLE_S])
    return dict(zip(names, np.concatenate(rows).mean(axis=0)))


def test_mean_mesh_forces_match_the_engine_and_torque_balance(decoded, offline_run):
    import numpy as np

    _, summary = offline_run
    by_topic, _ = decoded
    means = means_after_settle(by_topic["/mesh_forces"], "mesh_names", "force_n")
    # The same run's summary.json (every engine sample after the settle): decimation by 10
    # keeps the mean (no mesh harmonic aliases to 0 Hz below order 32).
    for name, ref in summary["mesh_force_mean_n"].items():
        assert abs(means[name] - ref) <= 0.01 * abs(ref) + 1.0, (name, means[name], ref)
    # Static torque balance: the mean sun-planet force equals the ideal quasi-static force
    # T_sun / (meshes * r_b,s * cos(beta_b)) that the engine reports.
    sp = [v for n, v in means.items() if n.startswith("sun_planet")]
    ideal = summary["ideal_mesh_force_n"]
    assert abs(np.mean(sp) - ideal) <= 0.02 * ideal, (np.mean(sp), ideal)


def test_joint_states_carry_the_input_speed(decoded):
    import numpy as np

    by_topic, _ = decoded
    js = [m for _, m in by_topic["/joint_states"]]
    k = list(js[0].name).index("sun")
    w = np.array([m.velocity[k] for m in js[len(js) // 2 :]])
    assert np.all(np.abs(w - SPEED_9000_RPM) < 0.01 * SPEED_9000_RPM)


def test_spectrum_reads_a_rosbags_recording_like_the_live_test(offline_run, tmp_path):
    """`gearbox_twin spectrum --bag` on a bag written by the rosbags writer, as
    test_node_bag.py records the live node (namespaced topics, rosbags' own metadata.yaml,
    no QoS profiles), with a lost message: the longest gap-free stretch is analysed."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    out, _ = offline_run
    ts = typestore_with_msgs()
    live = tmp_path / "live_style"
    with Reader(out / "bag") as r, Writer(live, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {
            c.topic: w.add_connection("/gbt_ns" + c.topic, c.msgtype, typestore=ts)
            for c in r.connections
        }
        k = 0
        for c, t, raw in r.messages():
            if c.topic == "/vibration":
                k += 1
                if k == 5:  # drop one batch: a gap after 4 x 20 ms
                    continue
            w.write(conns[c.topic], t, bytes(raw))
    spec = tmp_path / "spec"
    proc = subprocess.run(
        [cli_binary(), "spectrum", "--bag", str(live), "--topic", "vibration", "--out", str(spec)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    with open(spec / "bag_spectrum.json") as fh:
        res = json.load(fh)
    assert res["topic"] == "/gbt_ns/vibration"
    assert res["gaps"] == 1
    assert res["speed_source"] == "joint_states"
    assert res["samples"] == round((DURATION_S - 5 * 0.02) * 51200)
    fm = max((p for p in res["report"]["peaks"] if p["frequency_hz"] > 1000), key=lambda p: p["amplitude"])
    assert abs(fm["frequency_hz"] - Z_SUN * SPEED_9000_RPM / (2 * math.pi)) <= res["report"]["resolution_hz"]
    bad = subprocess.run(
        [cli_binary(), "spectrum", "--bag", str(live), "--topic", "/vibration_nope", "--out", str(spec)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "has no topic" in bad.stderr


def test_bearing_loads_match_the_engine_summary(decoded, offline_run):
    """The bag's bearing and support loads are the engine's (`Model::support_forces`): their
    means after the settle equal the same run's summary.json `support_force_mean` (every
    engine sample) to 1 % + 1 N, the decimation by 10 keeping the mean."""
    _, summary = offline_run
    by_topic, _ = decoded
    means = means_after_settle(by_topic["/bearing_forces"], "row_names", "load")
    ref = summary["support_force_mean"]
    assert set(ref) == set(means)
    for name, value in ref.items():
        assert abs(means[name] - value) <= 0.01 * abs(value) + 1.0, (name, means[name], value)
    assert abs(means["planet1_bearing_left_tangential_n"]) > 1000.0
