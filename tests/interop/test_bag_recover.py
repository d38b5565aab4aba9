"""A recording killed with SIGKILL (issue 17): `gearbox_twin run --duration 20` is killed
while it writes its bag; the bag then has no metadata.yaml and an MCAP cut in a chunk, which
rosbags refuses. `gearbox_twin bag recover DIR` rebuilds it from the complete records; rosbags
then reads every recovered message, and at most one chunk interval before the kill is lost.

No DDS is opened here (files only), but tests/interop/run.sh runs it with the others.
"""

import json
import os
import signal
import subprocess
import time

from test_offline_bag import TOPICS, cli_binary, typestore_with_msgs

# BagOptions::default: 4 MiB uncompressed chunks (about 2 MiB with LZ4) and the writer's 1 MiB
# buffer: what can be lost at a kill
MAX_LOSS_BYTES = 5 << 20


def test_a_killed_recording_is_recovered_and_read_by_rosbags(ros_venv, tmp_path):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [cli_binary(), "run", "--duration", "20", "--out", str(out), "--csv-every", "64"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    mcap = out / "bag" / "bag_0.mcap"
    deadline = time.monotonic() + 120
    try:
        # kill it mid-recording, with several chunks on disk
        while time.monotonic() < deadline:
            if mcap.exists() and mcap.stat().st_size > 12 << 20:
                break
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            time.sleep(0.05)
        else:
            raise AssertionError("the bag did not grow past 12 MiB in 120 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    bag = out / "bag"
    assert not (bag / "metadata.yaml").exists()
    killed_size = mcap.stat().st_size
    # unreadable as it stands
    ts = typestore_with_msgs()
    try:
        with AnyReader([bag], default_typestore=ts) as reader:
            list(reader.messages())
        readable = True
    except Exception:
        readable = False
    assert not readable, "rosbags read an unfinished bag"

    r = subprocess.run([cli_binary(), "bag", "recover", str(bag)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["messages"] > 0 and report["topics"] == len(TOPICS), report
    assert os.path.getsize(report["damaged_copy"]) == killed_size
    # at most one chunk interval (plus the writer's buffer) lost: the rewritten file (same
    # chunking and compression, plus its summary) is nearly as large as what was on disk
    assert os.path.getsize(mcap) >= killed_size - MAX_LOSS_BYTES, (os.path.getsize(mcap), killed_size)

    counts = {t: 0 for t in TOPICS}
    next_index = None
    with AnyReader([bag], default_typestore=ts) as reader:
        for conn, _t, raw in reader.messages():
            m = ts.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic == "/vibration":
                # contiguous from the start: nothing in the middle is lost
                if next_index is not None:
                    assert m.first_sample_index == next_index
                next_index = m.first_sample_index + m.samples_per_channel
    assert counts == report["messages_per_topic"], (counts, report)
    vib_s = (next_index - 1) / 51200.0
    print(
        f"killed at {killed_size / 2**20:.1f} MiB on disk; recovered {report['messages']} messages, "
        f"{vib_s:.2f} s of vibration, {os.path.getsize(mcap) / 2**20:.1f} MiB"
    )
    assert vib_s > 1.0
