"""Parameters from rclpy through the node's parameter services (all six rcl_interfaces
services): valid sets apply, invalid ones are refused with a reason, structural ones and
time_mode are refused at run time (unless set to the value in force), atomic sets are all or
nothing, every parameter is described (description with unit, range, read_only), and every
refusal is logged to /rosout and counted in /diagnostics."""

import pytest

from node_helpers import (
    level_of,
    Collector,
    diag_values,
    reliable_qos,
    spin_until,
    node_rig,
)


@pytest.fixture(scope="module")
def rig(ros_venv, private_netns):
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Log
    from rcl_interfaces.srv import (
        DescribeParameters,
        GetParameterTypes,
        GetParameters,
        ListParameters,
        SetParameters,
        SetParametersAtomically,
    )

    def endpoints(r):
        r.set = r.node.create_client(SetParameters, f"{r.gb.fq_name}/set_parameters")
        r.get = r.node.create_client(GetParameters, f"{r.gb.fq_name}/get_parameters")
        r.list = r.node.create_client(ListParameters, f"{r.gb.fq_name}/list_parameters")
        r.describe = r.node.create_client(DescribeParameters, f"{r.gb.fq_name}/describe_parameters")
        r.types = r.node.create_client(GetParameterTypes, f"{r.gb.fq_name}/get_parameter_types")
        r.atomic = r.node.create_client(SetParametersAtomically, f"{r.gb.fq_name}/set_parameters_atomically")
        r.rosout = Collector(r.node, Log, "/rosout", qos=reliable_qos(100))
        r.diag = Collector(r.node, DiagnosticArray, "/diagnostics", keep=20)

    for r in node_rig("param", "param_probe", endpoints):
        for c in (r.set, r.get, r.list, r.describe, r.types, r.atomic):
            assert spin_until(r.node, c.service_is_ready, 15.0), f"{c.srv_name} not ready"
        yield r


def call(r, client, request, timeout=10.0):
    fut = client.call_async(request)
    assert spin_until(r.node, fut.done, timeout), f"{client.srv_name}: no answer in {timeout} s"
    return fut.result()


def pvalue(v):
    from rcl_interfaces.msg import ParameterType, ParameterValue

    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    return pv


def set_param(r, name, value, timeout=10.0):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters

    req = SetParameters.Request()
    p = Parameter()
    p.name, p.value = name, pvalue(value)
    req.parameters = [p]
    res = call(r, r.set, req, timeout)
    assert len(res.results) == 1
    return res.results[0]


def get_param(r, name):
    from rcl_interfaces.srv import GetParameters

    req = GetParameters.Request()
    req.names = [name]
    return call(r, r.get, req).values[0]


def test_list_contains_node_settings_and_engine_leaves(rig):
    from rcl_interfaces.srv import ListParameters

    names = set(call(rig, rig.list, ListParameters.Request()).result.names)
    for n in (
        "time_mode",
        "publish.vibration_batch_s",
        "gearbox.meshes.sun_planet.backlash_m",
        "gearbox.gears.sun_teeth",
        "gearbox.operating.torque_slew_n_m_s",
        "use_sim_time",
    ):
        assert n in names, n
    assert len([n for n in names if n.startswith("gearbox.")]) > 50


def test_valid_sets_apply(rig):
    r = set_param(rig, "gearbox.meshes.sun_planet.backlash_m", 5e-5)
    assert r.successful, r.reason
    assert get_param(rig, "gearbox.meshes.sun_planet.backlash_m").double_value == 5e-5
    r = set_param(rig, "publish.energy_rate_hz", 20.0)
    assert r.successful, r.reason
    assert get_param(rig, "publish.energy_rate_hz").double_value == 20.0
    assert spin_until(rig.node, lambda: "parameter set: gearbox.meshes.sun_planet.backlash_m" in rig.gb.log_text(), 5.0)
    # run-time settings of the real-time policy and the solver (docs/ros_node.md, docs/solver.md)
    for name, value in (("realtime.lead_s", 0.01), ("gearbox.solver.locate_contact_events", True)):
        r = set_param(rig, name, value)
        assert r.successful, r.reason
    assert get_param(rig, "realtime.lead_s").double_value == 0.01
    assert get_param(rig, "gearbox.solver.locate_contact_events").bool_value is True


@pytest.mark.parametrize(
    "name,value,reason_part",
    [
        ("gearbox.meshes.sun_planet.backlash_m", -1.0, "backlash"),
        ("gearbox.meshes.sun_planet.backlash_m", "wide", "type"),
        ("publish.energy_rate_hz", -3.0, "must be in [0.1, 1000]"),
        ("publish.energy_rate_hz", float("nan"), "finite"),
        ("gearbox.gears.sun_teeth", 50, "structural"),
        ("gearbox.gears.planet_angles_deg.1", 91.0, "structural"),
        ("time_mode", "fast", "read-only"),
        ("realtime.sched_fifo_priority", 10, "read-only"),
        ("realtime.lock_memory", True, "read-only"),
        ("realtime.lead_s", 0.5, "must be in [0, 0.2]"),
        ("no_such_parameter", 1.0, "undeclared"),
    ],
)
def test_invalid_sets_are_refused_with_a_reason(rig, name, value, reason_part):
    before = get_param(rig, name) if not name.startswith("no_such") else None
    r = set_param(rig, name, value)
    assert not r.successful, f"{name} = {value!r} was accepted"
    assert reason_part.lower() in r.reason.lower(), r.reason
    if before is not None:
        after = get_param(rig, name)
        assert after == before, "refused set changed the value"


def test_refusals_are_logged_and_in_diagnostics(rig):
    set_param(rig, "gearbox.gears.ring_teeth", 120)

    def logged():
        return any(m.level == 30 and "refused" in m.msg and "structural" in m.msg for m in rig.rosout.msgs)

    assert spin_until(rig.node, logged, 10.0), [m.msg for m in rig.rosout.msgs][-5:]

    def diag_counts():
        for m in reversed(rig.diag.msgs):
            vals, st = diag_values(m, ": configuration")
            if vals and st.hardware_id == rig.gb.fq_name:
                return int(vals["parameters_refused"]) >= 1 and level_of(st) == 1
        return False

    assert spin_until(rig.node, diag_counts, 5.0)


def describe(r, names):
    from rcl_interfaces.srv import DescribeParameters

    req = DescribeParameters.Request()
    req.names = list(names)
    return call(r, r.describe, req).descriptors


def test_every_parameter_is_described(rig):
    """Issue 17 item 6: ros2-client's placeholder "(description missing, not implemented)"
    is gone; descriptions carry units, ranges come from the validation, structural and
    start-only parameters are read_only."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import ListParameters

    names = list(call(rig, rig.list, ListParameters.Request()).result.names)
    ds = describe(rig, names)
    assert [d.name for d in ds] == names
    for d in ds:
        assert d.description and "not implemented" not in d.description, d.name
    by = {d.name: d for d in ds}
    b = by["gearbox.meshes.sun_planet.backlash_m"]
    assert "[m]" in b.description and b.type == ParameterType.PARAMETER_DOUBLE, b
    assert len(b.floating_point_range) == 1
    assert (b.floating_point_range[0].from_value, b.floating_point_range[0].to_value) == (0.0, 2e-3)
    assert not b.read_only
    teeth = by["gearbox.gears.sun_teeth"]
    assert teeth.read_only and teeth.type == ParameterType.PARAMETER_INTEGER
    assert teeth.integer_range[0].from_value == 6
    for n in ("time_mode", "realtime.sched_fifo_priority", "realtime.lock_memory", "gearbox.bodies.dof_set"):
        assert by[n].read_only, n
    lead = by["realtime.lead_s"]
    assert "[s]" in lead.description and lead.floating_point_range[0].to_value == 0.2
    assert by["use_sim_time"].type == ParameterType.PARAMETER_BOOL
    # as rclcpp: a name that is not a parameter gives an empty answer
    assert describe(rig, ["time_mode", "no_such_parameter"]) == []


def test_parameter_types(rig):
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import GetParameterTypes

    req = GetParameterTypes.Request()
    req.names = ["gearbox.meshes.sun_planet.backlash_m", "gearbox.gears.sun_teeth", "time_mode",
                 "realtime.lock_memory", "no_such_parameter"]
    assert list(call(rig, rig.types, req).types) == [
        ParameterType.PARAMETER_DOUBLE,
        ParameterType.PARAMETER_INTEGER,
        ParameterType.PARAMETER_STRING,
        ParameterType.PARAMETER_BOOL,
        ParameterType.PARAMETER_NOT_SET,
    ]


def test_read_only_parameters_accept_their_value_in_force(rig):
    """A dumped parameter file loads back: structural and start-only parameters set to the
    value in force succeed and change nothing (issue 17 item 6)."""
    for name in ("gearbox.gears.sun_teeth", "time_mode", "gearbox.gears.planet_angles_deg.1"):
        before = get_param(rig, name)
        value = {1: before.bool_value, 2: before.integer_value, 3: before.double_value,
                 4: before.string_value}[before.type]
        r = set_param(rig, name, value)
        assert r.successful, (name, r.reason)
        assert get_param(rig, name) == before


def test_atomic_sets_are_all_or_nothing(rig):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParametersAtomically

    def atomic(pairs):
        req = SetParametersAtomically.Request()
        for n, v in pairs:
            p = Parameter()
            p.name, p.value = n, pvalue(v)
            req.parameters.append(p)
        return call(rig, rig.atomic, req).result

    a, b = "publish.joint_state_rate_hz", "gearbox.meshes.ring_planet.backlash_m"
    before = (get_param(rig, a), get_param(rig, b))
    r = atomic([(a, 25.0), (b, 6e-5), ("publish.energy_rate_hz", -1.0)])
    assert not r.successful and "publish.energy_rate_hz" in r.reason, r.reason
    assert (get_param(rig, a), get_param(rig, b)) == before, "a refused atomic set changed something"
    r = atomic([(a, 25.0), (b, 6e-5)])
    assert r.successful, r.reason
    assert get_param(rig, a).double_value == 25.0 and get_param(rig, b).double_value == 6e-5


def test_list_by_prefix_and_depth(rig):
    from rcl_interfaces.srv import ListParameters

    req = ListParameters.Request()
    req.prefixes, req.depth = ["publish"], 2
    res = call(rig, rig.list, req).result
    assert set(res.names) == {"publish.vibration_batch_s", "publish.mesh_force_rate_hz",
                              "publish.mesh_force_batch_s", "publish.energy_rate_hz",
                              "publish.joint_state_rate_hz", "publish.features_window_s"}, res.names
    assert list(res.prefixes) == ["publish"]
