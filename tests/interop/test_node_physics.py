"""Physics seen from rclpy: rclpy publishes input speed and load torque, and the node's
published vibration and mesh forces agree with the gearbox's kinematics and statics.

* mesh frequency of the vibration = Z_s * sun speed / 2 pi (carrier fixed) within the FFT
  resolution, before and after a speed step;
* mean mesh force per helix half = T_load / (N * 2 * r_b,ring * cos beta_b) (r_b,ring = 0.2079 m,
  beta_b = 18.4203 deg, N = 5), identical through sun and ring meshes;
* load-sharing coefficients near 1 for the ideal (error-free) gearbox;
* a load-torque step shows in the published mesh forces within 50 ms of wall time.
"""

import math
import statistics
import time

import numpy as np
import pytest

from node_helpers import (
    BETA_B_DEG,
    N_PLANETS,
    R_BASE_RING_M,
    RATED_TORQUE_N_M,
    SPEED_9000_RPM,
    Z_SUN,
    Collector,
    diag_values,
    float64,
    mesh_frequency_hz,
    spectrum,
    spin_for,
    spin_until,
    node_rig,
)


def mesh_force_expected(torque):
    return torque / (N_PLANETS * 2.0 * R_BASE_RING_M * math.cos(math.radians(BETA_B_DEG)))


@pytest.fixture(scope="module")
def rig(ros_venv, private_netns):
    from diagnostic_msgs.msg import DiagnosticArray
    from gearbox_twin_msgs.msg import LoadSharing, MeshForceBatch, VibrationBatch

    def endpoints(r):
        r.input_publishers()
        r.vib = Collector(r.node, VibrationBatch, r.gb.topic("vibration"), keep=400)
        r.mesh = Collector(r.node, MeshForceBatch, r.gb.topic("mesh_forces"), keep=400)
        r.ls = Collector(r.node, LoadSharing, r.gb.topic("load_sharing"), keep=100)
        r.diag = Collector(r.node, DiagnosticArray, "/diagnostics", keep=50)

    for r in node_rig("phys", "physics_probe", endpoints):
        r.wait_inputs_matched()
        yield r


def inputs_in_force(r):
    for m in reversed(r.diag.msgs):
        vals, _ = diag_values(m, ": inputs")
        if vals and any(s.hardware_id == r.gb.fq_name for s in m.status):
            try:
                return float(vals["input_speed_rad_s"]), float(vals["load_torque_n_m"])
            except ValueError:
                return None
    return None


def drive(r, speed, torque, timeout=30.0):
    """Set the inputs and wait until the engine applies them (its slew limit)."""
    r.speed.publish(float64(speed))
    r.torque.publish(float64(torque))

    def settled():
        v = inputs_in_force(r)
        return v is not None and abs(v[0] - speed) <= 1e-3 * max(speed, 1) and abs(v[1] - torque) <= 1e-3 * max(torque, 1)

    ok = spin_until(r.node, settled, timeout)
    assert ok, f"inputs not in force after {timeout} s: {inputs_in_force(r)}; log:\n{r.gb.log_text()[-2000:]}"
    # Let the transient die out.
    spin_for(r.node, 1.0)


def contiguous_tail(msgs, count_attr, seconds):
    """The longest run of gap-free batches at the end, limited to `seconds` of data."""
    out = []
    for m in reversed(msgs):
        if out:
            nxt = out[0]
            if m.first_sample_index + getattr(m, count_attr) != nxt.first_sample_index:
                break
        out.insert(0, m)
        if sum(getattr(x, count_attr) for x in out) / m.sample_rate_hz >= seconds:
            break
    return out


def collect(r, seconds):
    r.vib.clear()
    r.mesh.clear()
    r.ls.clear()
    spin_for(r.node, seconds + 0.2)


@pytest.mark.parametrize("rpm", [9000.0, 4500.0])
def test_mesh_frequency_follows_sun_speed(rig, rpm):
    speed = rpm * 2 * math.pi / 60
    drive(rig, speed, RATED_TORQUE_N_M)
    collect(rig, 1.0)
    batches = contiguous_tail(rig.vib.msgs, "samples_per_channel", 1.0)
    assert sum(b.samples_per_channel for b in batches) >= 0.9 * batches[0].sample_rate_hz
    f_expected = Z_SUN * speed / (2 * math.pi)
    # The strongest line of the housing vibration above 1 kHz (below it lie the unbalance
    # lines f_p, f_r) is a mesh harmonic k f_m: f_m = f_peak / k within the FFT resolution.
    # And there is a line at f_m itself (within one bin) far above the spectral floor.
    f_global, resolution, n = mesh_frequency_hz(batches, band=(1000.0, 25600.0))
    k = max(1, round(f_global / f_expected))
    f_mesh = f_global / k
    freqs, spec = spectrum(batches)
    i = int(round(f_expected / resolution))
    local = spec[i - 1 : i + 2]
    floor = float(np.median(spec[(freqs > 100) & (freqs < 20000)]))
    print(
        f"rpm {rpm}: expected mesh frequency {f_expected:.2f} Hz, strongest line {f_global:.2f} Hz = "
        f"harmonic {k} -> f_m {f_mesh:.3f} Hz; resolution {resolution:.3f} Hz, {n} samples; "
        f"line at f_m {local.max() / floor:.0f} x the floor"
    )
    assert k <= 4
    assert abs(f_mesh - f_expected) <= resolution
    assert local.max() > 20 * floor, "no spectral line at the mesh frequency"


def test_mean_mesh_force_matches_torque_and_load_sharing_is_near_one(rig):
    drive(rig, SPEED_9000_RPM, RATED_TORQUE_N_M)
    collect(rig, 1.0)
    batches = contiguous_tail(rig.mesh.msgs, "samples_per_mesh", 1.0)
    names = list(batches[0].mesh_names)
    forces = np.concatenate([np.asarray(b.force_n).reshape(-1, len(names)) for b in batches])
    means = forces.mean(axis=0)
    expected = mesh_force_expected(RATED_TORQUE_N_M)
    print("expected per-half mesh force", round(expected, 1), "N; means:", dict(zip(names, np.round(means, 1))))
    for name, mean in zip(names, means):
        assert abs(mean - expected) <= 0.05 * expected, f"{name}: mean {mean:.1f} N vs {expected:.1f} N"
    # The two helix halves of one mesh together carry exactly twice the per-half force.
    for i in range(0, len(names), 2):
        assert names[i].endswith("_left") and names[i + 1].endswith("_right")
        pair = 0.5 * (means[i] + means[i + 1])
        assert abs(pair - expected) <= 0.01 * expected, f"{names[i]}: pair mean {pair:.1f} N vs {expected:.1f} N"
    assert np.all(np.isfinite(forces))
    contact = np.concatenate([np.asarray(b.contact_state) for b in batches])
    assert set(np.unique(contact)) <= {0, 1, 2}

    ls = rig.ls.msgs
    assert ls, "no load_sharing messages"
    for m in ls:
        for arr in (m.sun_left_mean, m.sun_right_mean, m.ring_left_mean, m.ring_right_mean):
            assert all(abs(x - 1.0) <= 0.02 for x in arr), list(arr)
        # B = maximum over the window of the instantaneous coefficient: the mesh-stiffness ripple
        # of the sequentially phased planets makes it exceed 1 even for the ideal gearbox.
        for b in (m.b_s, m.b_s_prime, m.b_r, m.b_r_prime):
            assert 1.0 - 1e-9 <= b <= 2.0, (m.b_s, m.b_s_prime, m.b_r, m.b_r_prime)
    print("load sharing B_s, B_s', B_r, B_r' of the last window:", ls[-1].b_s, ls[-1].b_s_prime, ls[-1].b_r, ls[-1].b_r_prime)


def test_load_step_shows_in_mesh_forces_within_50_ms(rig):
    drive(rig, SPEED_9000_RPM, RATED_TORQUE_N_M)
    latencies = []
    levels = [RATED_TORQUE_N_M * 0.5, RATED_TORQUE_N_M]
    for i in range(6):
        new = levels[i % 2]
        old = levels[(i + 1) % 2]
        f_old, f_new = mesh_force_expected(old), mesh_force_expected(new)
        threshold = f_old + 0.1 * (f_new - f_old)  # 10 % of the step visible
        spin_for(rig.node, 0.5)
        rig.mesh.clear()
        t0 = time.monotonic()
        rig.torque.publish(float64(new))

        def shows(m):
            # Batch mean over all meshes: averages out the mesh-stiffness ripple.
            mean = float(np.mean(m.force_n))
            return mean > threshold if new > old else mean < threshold

        def seen():
            return any(shows(m) for _, m in rig.mesh.items)

        assert spin_until(rig.node, seen, 2.0), "load step never showed"
        t_seen = next(t for t, m in rig.mesh.items if shows(m))
        latencies.append((t_seen - t0) * 1000.0)
    print("load-step latencies [ms]:", [round(x, 1) for x in latencies], "median", round(statistics.median(latencies), 1))
    assert statistics.median(latencies) <= 50.0


def test_data_is_published_only_after_it_has_happened(rig):
    """The physics computes realtime.lead_s (20 ms) ahead of the wall clock, and the publisher
    holds every batch until the wall clock has passed the end of its data (docs/ros_node.md,
    "Time and the real-time policy"): no subscriber ever receives data from the future.
    Realtime stamps are system-clock time, as is time.time() here."""
    drive(rig, SPEED_9000_RPM, RATED_TORQUE_N_M)
    rig.vib.clear()
    spin_for(rig.node, 2.0)
    early = []
    for wall, m in zip(rig.vib.wall_times, rig.vib.msgs):
        end = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 + m.samples_per_channel / m.sample_rate_hz
        early.append(end - wall)
    assert len(early) >= 50, len(early)
    # without the hold a batch would arrive up to the lead (20 ms) before its data's end
    assert max(early) <= 0.001, f"a batch arrived {max(early) * 1e3:.1f} ms before its data's end"
    print("vibration arrival after the end of its data [ms]: min", round(-max(early) * 1e3, 2), "median", round(-statistics.median(early) * 1e3, 2))
