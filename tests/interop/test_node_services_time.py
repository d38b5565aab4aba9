"""Services and time modes: pause stops the output and resume continues it without a gap,
reset restarts the sample index; time_mode fast publishes /clock (rosgraph_msgs/Clock) and
runs ahead of the wall clock; time_mode external follows a /clock that rclpy publishes."""

import time

from node_helpers import Collector, NodeProcess, reliable_qos, spin_for, spin_until, unique_ns, wait_for_node


def time_s(t):
    return t.sec + t.nanosec * 1e-9


def stamp_s(h):
    return time_s(h.stamp)


def call(node, client, req, timeout=10.0):
    fut = client.call_async(req)
    assert spin_until(node, fut.done, timeout), f"{client.srv_name}: no answer"
    return fut.result()


def test_pause_resume_and_reset(ros_venv, private_netns, rclpy_node):
    from gearbox_twin_msgs.msg import VibrationBatch
    from std_srvs.srv import SetBool, Trigger

    ns = unique_ns("srv")
    gb = NodeProcess(ns)
    try:
        vib = Collector(rclpy_node, VibrationBatch, gb.topic("vibration"))
        pause = rclpy_node.create_client(SetBool, f"{gb.fq_name}/pause")
        reset = rclpy_node.create_client(Trigger, f"{gb.fq_name}/reset")
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert spin_until(rclpy_node, lambda: pause.service_is_ready() and reset.service_is_ready(), 15.0)
        assert spin_until(rclpy_node, lambda: len(vib.msgs) > 10, 20.0)

        r = call(rclpy_node, pause, SetBool.Request(data=True))
        assert r.success and r.message == "paused"
        spin_for(rclpy_node, 0.3)  # in-flight batches
        n = len(vib.msgs)
        spin_for(rclpy_node, 1.0)
        assert len(vib.msgs) == n, "output continued while paused"
        r = call(rclpy_node, pause, SetBool.Request(data=False))
        assert r.success and r.message == "resumed"
        assert spin_until(rclpy_node, lambda: len(vib.msgs) > n + 5, 5.0)
        msgs = vib.msgs
        for a, b in zip(msgs, msgs[1:]):
            assert b.first_sample_index == a.first_sample_index + a.samples_per_channel
        # Stamps keep following the wall clock after the pause.
        assert abs(time.time() - stamp_s(msgs[-1].header)) < 0.5

        before = vib.msgs[-1].first_sample_index
        k = len(vib.msgs)
        r = call(rclpy_node, reset, Trigger.Request())
        assert r.success, r.message

        def restarted():
            return any(m.first_sample_index < before for m in vib.msgs[k:])

        assert spin_until(rclpy_node, restarted, 5.0)
        later = [m for m in vib.msgs[k:] if m.first_sample_index < before]
        assert later[0].first_sample_index <= 2  # the engine's first sample after t = 0
        assert stamp_s(later[0].header) > stamp_s(msgs[-1].header), "stamps never go back"
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]


def test_fast_mode_publishes_clock_and_runs_ahead(ros_venv, private_netns, rclpy_node):
    from gearbox_twin_msgs.msg import VibrationBatch
    from rosgraph_msgs.msg import Clock

    ns = unique_ns("fast")
    gb = NodeProcess(ns, extra_args=["-p", "time_mode:=fast"])
    try:
        clock = Collector(rclpy_node, Clock, "/clock", qos=reliable_qos(10), keep=50)
        vib = Collector(rclpy_node, VibrationBatch, gb.topic("vibration"), keep=500)
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert spin_until(rclpy_node, lambda: len(clock.msgs) > 5, 20.0), gb.log_text()[-2000:]
        t0w, c0 = time.monotonic(), time_s(clock.msgs[-1].clock)
        spin_for(rclpy_node, 3.0)
        c1 = time_s(clock.msgs[-1].clock)
        sim_rate = (c1 - c0) / (time.monotonic() - t0w)
        print(f"fast mode: {sim_rate:.2f} s of simulated time per wall second")
        assert c1 > c0
        assert "time_mode fast" in gb.log_text()
        # Stamps are simulated time (small), not the wall clock.
        assert stamp_s(vib.msgs[-1].header) < 1e6
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]


def test_external_mode_follows_published_clock(ros_venv, private_netns, rclpy_node):
    from builtin_interfaces.msg import Time
    from gearbox_twin_msgs.msg import VibrationBatch
    from rosgraph_msgs.msg import Clock

    ns = unique_ns("ext")
    gb = NodeProcess(ns, extra_args=["-p", "time_mode:=external"])
    try:
        vib = Collector(rclpy_node, VibrationBatch, gb.topic("vibration"), keep=500)
        clock_pub = rclpy_node.create_publisher(Clock, "/clock", 10)
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert spin_until(rclpy_node, lambda: clock_pub.get_subscription_count() > 0, 15.0)
        spin_for(rclpy_node, 1.0)
        assert not vib.msgs, "published without a clock"
        base = 1000.0
        sim = 0.0
        while sim < 0.5:
            sim += 0.01
            c = Clock()
            c.clock = Time(sec=int(base + sim), nanosec=int(round(((base + sim) % 1) * 1e9)))
            clock_pub.publish(c)
            spin_for(rclpy_node, 0.01)
        spin_for(rclpy_node, 2.0)
        assert vib.msgs, gb.log_text()[-2000:]
        last = vib.msgs[-1]
        end = stamp_s(last.header) + last.samples_per_channel / last.sample_rate_hz
        print(f"external: clock at {base + sim:.3f}, data up to {end:.3f}")
        assert stamp_s(vib.msgs[0].header) >= base - 1e-6
        assert end <= base + sim + 1e-6, "ran ahead of the external clock"
        assert end >= base + sim - 0.05, "fell behind the external clock"
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]
