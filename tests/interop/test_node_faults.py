"""Ground truth and condition indicators over ROS 2: `fault_state` is latched (a late-joining
transient-local subscriber gets it), a fault switched on at run time through rclpy's
parameter service appears in `fault_state` and in the signal (the sun-fault sideband energy
of `features` rises), and `features` arrive at 1 Hz with finite values."""

import math

import pytest

from node_helpers import (
    spin_for,
    spin_until,
    node_rig,
)

CRACK = "[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.9}]"


def latched_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


@pytest.fixture(scope="module")
def rig(ros_venv, private_netns):
    from rcl_interfaces.srv import SetParameters

    def endpoints(r):
        r.set = r.node.create_client(SetParameters, f"{r.gb.fq_name}/set_parameters")

    for r in node_rig("faults", "faults_probe", endpoints):
        assert spin_until(r.node, r.set.service_is_ready, 15.0), "set_parameters not ready"
        yield r


def subscribe(r, msg_type, topic, qos):
    got = []
    sub = r.node.create_subscription(msg_type, r.gb.topic(topic), got.append, qos)
    return got, sub


def set_faults(r, text):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    req = SetParameters.Request()
    p = Parameter()
    p.name = "gearbox.faults"
    p.value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=text)
    req.parameters = [p]
    fut = r.set.call_async(req)
    assert spin_until(r.node, fut.done, 10.0), "set_parameters: no answer in 10 s"
    return fut.result().results[0]


def test_late_joiner_gets_the_latched_fault_state_and_a_run_time_fault_shows_in_it_and_the_signal(rig):
    from gearbox_twin_msgs.msg import ConditionFeatures, FaultState
    from node_helpers import reliable_qos

    # join late: the node has published its (empty) state long before this subscription
    spin_for(rig.node, 2.0)
    states, _s = subscribe(rig, FaultState, "fault_state", latched_qos())
    assert spin_until(rig.node, lambda: len(states) >= 1, 10.0), "no latched fault_state"
    assert list(states[-1].faults) == []

    feats, _f = subscribe(rig, ConditionFeatures, "features", reliable_qos(10))
    assert spin_until(rig.node, lambda: len(feats) >= 2, 10.0), f"{len(feats)} features in 10 s"
    for m in feats:
        assert list(m.channel_names) == ["acc_planet1", "acc_top"]
        assert abs(m.window_s - 1.0) < 1e-9
        assert abs(m.mesh_frequency_hz - 7200.0) < 2.0, m.mesh_frequency_hz
        n_m = len(m.members)
        assert n_m == 3 and len(m.fm4) == 2 * n_m and len(m.revolutions) == 2 * n_m
        assert len(m.mesh_harmonic_amplitudes) == 2 * m.mesh_harmonics
        for arr in (m.rms, m.peak, m.crest_factor, m.kurtosis, m.mesh_harmonic_amplitudes,
                    m.sideband_energy_sun, m.sideband_energy_planet, m.sideband_energy_ring,
                    m.fm0, m.fm4, m.residual_kurtosis):
            assert all(math.isfinite(v) for v in arr)
    healthy_sb = feats[-1].sideband_energy_sun[0]
    healthy_fm0 = feats[-1].fm0[0]

    t_set = len(states)  # before the call: the new state may arrive while it is answered
    res = set_faults(rig, CRACK)
    assert res.successful, res.reason
    assert spin_until(rig.node, lambda: len(states) > t_set, 10.0), "fault_state not republished"
    f = states[-1].faults
    assert len(f) == 1 and f[0].kind == "tooth_crack" and f[0].member == "sun"
    assert f[0].tooth == 3 and f[0].severity == 0.9 and f[0].active
    # the signal: wait for two whole windows after the change
    n = len(feats)
    assert spin_until(rig.node, lambda: len(feats) >= n + 2, 10.0), "features stopped"
    faulty = feats[-1]
    print(f"sun sideband energy {healthy_sb:.4g} -> {faulty.sideband_energy_sun[0]:.4g}; "
          f"sun fm0 {healthy_fm0:.3g} -> {faulty.fm0[0]:.3g}")
    # a cracked sun tooth modulates the mesh at N f_s (McFadden & Smith 1985): the sideband
    # energy at the sun fault frequency grows (FM0 of the sun too, tests/faults_and_sensors.rs)
    assert faulty.sideband_energy_sun[0] > 3.0 * healthy_sb
    assert faulty.fm0[0] > healthy_fm0

    # a late joiner now gets the faulty state, not the start-up one
    late, _l = subscribe(rig, FaultState, "fault_state", latched_qos())
    assert spin_until(rig.node, lambda: len(late) >= 1, 10.0)
    assert late[-1].faults[0].name == "tooth_crack@sun#3"

    # a bad fault list is refused with the reason and changes nothing
    res = set_faults(rig, "[{kind: tooth_crack, member: sun, tooth: 99, severity: 0.5}]")
    assert not res.successful and "faults.0.tooth" in res.reason
    spin_for(rig.node, 0.5)
    assert states[-1].faults[0].tooth == 3
