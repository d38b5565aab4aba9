"""DDS Security (issue 17 item 9): the node secured with an SROS2 keystore made by
launch_scripts/make_keystore.sh, under the standard environment (ROS_SECURITY_ENABLE,
ROS_SECURITY_STRATEGY, ROS_SECURITY_KEYSTORE, --enclave).

- Fail closed: under Enforce, a missing keystore or a keystore whose documents do not verify
  makes the node refuse to start with a clear error; under Permissive it runs unsecured and
  says so.
- Secured: a secured peer of the same keystore (the RustDDS program
  `gearbox_twin_secure_peer`, crates/gearbox_twin_node/src/secure_peer.rs: the Fast DDS and Cyclone DDS wheels here
  carry no security plugins) receives the vibration stream; an unsecured rclpy peer neither
  discovers the node's topics nor receives anything; a peer with an identity from another CA
  receives nothing.

Needs the node and gearbox_twin_secure_peer built with the cargo feature `security`
(tests/interop/run.sh builds both); skipped when the peer is not there.
"""

import json
import os
import subprocess
import time

import pytest

from node_helpers import REPO, NodeProcess, spin_for, spin_until, unique_ns, wait_for_node

PEER = os.environ.get(
    "GEARBOX_TWIN_SECURE_PEER_BIN",
    os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target")), "release", "gearbox_twin_secure_peer"),
)
MAKE_KEYSTORE = os.path.join(REPO, "launch_scripts", "make_keystore.sh")


@pytest.fixture(scope="module")
def keystores(tmp_path_factory):
    if not os.path.isfile(PEER):
        pytest.skip(f"{PEER} not built (cargo build --release --bin gearbox_twin_secure_peer --features security)")
    base = tmp_path_factory.mktemp("sros2")
    ks, other = str(base / "keystore"), str(base / "other_keystore")
    subprocess.run([MAKE_KEYSTORE, ks, "/gearbox_twin", "/peer"], check=True, capture_output=True)
    subprocess.run([MAKE_KEYSTORE, other, "/peer"], check=True, capture_output=True)
    return ks, other


def secure_env(keystore, strategy="Enforce"):
    env = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": strategy}
    if keystore is not None:
        env["ROS_SECURITY_KEYSTORE"] = keystore
    return env


def exits_within(gb, seconds):
    try:
        return gb.proc.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        return None


def test_enforce_without_keystore_refuses_to_start(ros_venv, private_netns, tmp_path):
    gb = NodeProcess(unique_ns("secmissing"), env=secure_env(str(tmp_path / "no_such_keystore")),
                     extra_args=["--enclave", "/gearbox_twin"])
    try:
        rc = exits_within(gb, 15.0)
        assert rc not in (None, 0), f"the node ran without its keystore (rc {rc})"
        log = gb.log_text()
        assert "refusing to start" in log and "no enclave directory" in log, log[-2000:]
    finally:
        gb.stop()


def test_enforce_with_a_document_that_does_not_verify_refuses_to_start(ros_venv, private_netns, keystores, tmp_path):
    """The enclave's permissions signed by another CA: the files are there, but they do not
    verify against the keystore's permissions CA."""
    ks, other = keystores
    import shutil

    bad = tmp_path / "tampered"
    shutil.copytree(ks, bad, symlinks=True)
    shutil.copy(os.path.join(other, "enclaves", "peer", "permissions.p7s"),
                bad / "enclaves" / "gearbox_twin" / "permissions.p7s")
    gb = NodeProcess(unique_ns("sectamper"), env=secure_env(str(bad)), extra_args=["--enclave", "/gearbox_twin"])
    try:
        rc = exits_within(gb, 15.0)
        assert rc not in (None, 0), f"the node ran with a permissions document of another CA (rc {rc})"
        assert "cannot create the secured DDS participant" in gb.log_text(), gb.log_text()[-2000:]
    finally:
        gb.stop()


def test_permissive_without_keystore_runs_unsecured_and_says_so(rclpy_node, tmp_path):
    ns = unique_ns("secpermissive")
    gb = NodeProcess(ns, env=secure_env(str(tmp_path / "none"), strategy="Permissive"))
    try:
        assert wait_for_node(rclpy_node, ns), gb.log_text()[-2000:]
        assert "running WITHOUT security" in gb.log_text()
    finally:
        assert gb.stop() == 0, gb.log_text()[-2000:]


def run_peer(enclave_dir, ns, seconds):
    return subprocess.Popen([PEER, enclave_dir, ns, str(seconds)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def peer_result(p, timeout):
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err.decode()[-2000:]
    return json.loads(out.decode().strip().splitlines()[-1])


def test_secured_node_is_read_by_a_secured_peer_only(rclpy_node, keystores):
    from gearbox_twin_msgs.msg import VibrationBatch

    ks, other = keystores
    ns = unique_ns("secured")
    gb = NodeProcess(ns, env=secure_env(ks), extra_args=["--enclave", "/gearbox_twin"])
    try:
        time.sleep(1.0)
        assert gb.proc.poll() is None, gb.log_text()[-2000:]
        assert "DDS Security: enclave /gearbox_twin" in gb.log_text(), gb.log_text()[-2000:]
        received = []
        rclpy_node.create_subscription(VibrationBatch, f"{ns}/vibration", received.append, 10)
        trusted = run_peer(os.path.join(ks, "enclaves", "peer"), ns, 16.0)
        foreign = run_peer(os.path.join(other, "enclaves", "peer"), ns, 12.0)
        spin_for(rclpy_node, 12.0)
        ok, intruder = peer_result(trusted, 25.0), peer_result(foreign, 20.0)
        if ok["batches"] == 0:
            # The secured handshake between two RustDDS participants has now and then not
            # completed within the window (seen in earlier sessions, and once on 2026-12-25
            # on an otherwise idle machine, the node up and publishing). A second trusted
            # peer, a new participant, must then be let in; the foreign one was refused
            # either way.
            print(f"secured peer got nothing in 16 s ({ok}); a second one")
            ok = peer_result(run_peer(os.path.join(ks, "enclaves", "peer"), ns, 16.0), 25.0)
        topics = [name for name, _ in rclpy_node.get_topic_names_and_types()]
        print(f"secured peer {ok}, other CA {intruder}, unsecured rclpy: {len(received)} batches, topics {topics}")
        assert ok["batches"] > 50, (ok, gb.log_text()[-2000:])
        assert intruder["batches"] == 0, intruder
        assert received == [], f"the unsecured peer received {len(received)} batches"
        # (its own subscription puts {ns}/vibration in its graph; the node's others must not be)
        assert not [t for t in topics if t.startswith(ns) and t != f"{ns}/vibration"], topics
        assert not wait_for_node(rclpy_node, ns, timeout=1.0), "the unsecured peer sees the node in the graph"
    finally:
        assert gb.stop() == 0, gb.log_text()[-3000:]
