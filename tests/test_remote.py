"""Remote and plug-in policies: the openpi websocket protocol both ways, py:MODULE:FACTORY, failures.

Every server binds 127.0.0.1 on a free port; every wait is bounded by a timeout parameter.
"""

from __future__ import annotations

import json
import os
import socket
import textwrap
import threading
import time
import urllib.request

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from conftest import SMOKE, run_dill, save_tiny_policy
from remote_helpers import FaultyServer, OpenpiStyleServer, free_port

from dill_cli.config import load_section
from dill_cli.errors import DataError, DillError
from dill_cli.interface import Frame, Observation
from dill_cli.remote import protocol as pr
from dill_cli.remote.client import RemoteChunkPolicy, RemoteError, probe_server
from dill_cli.remote.server import PolicyServer, checkpoint_server_parts



def _obs(size: int = 32, seed: int = 0) -> Observation:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (size, size, 3), dtype=np.uint8)
    return Observation({"main": Frame(rgb, np.zeros((size, size), np.uint8))}, rng.normal(size=9).astype(np.float32))


class _Zeros:
    """A ChunkPolicy that remembers what it saw."""

    def __init__(self, delay: float = 0.0):
        self.delay, self.resets, self.seen = delay, 0, []

    def reset(self):
        self.resets += 1

    def predict_chunk(self, observation, instruction):
        time.sleep(self.delay)
        self.seen.append((sorted(observation.frames), observation.frames[next(iter(observation.frames))].rgb.shape,
                          instruction, observation.privileged))
        return np.full((3, 7), 0.5, np.float32)


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    """A random-weight dill checkpoint at the smoke profile's size (32 px, chunk 4), saved as training saves it."""
    path = tmp_path_factory.mktemp("policy") / "dill" / "confounded" / "policy.pt"
    return save_tiny_policy(path, action_scale=0.01, replan_every=2)


# --- the wire format -------------------------------------------------------------------------------------

def test_msgpack_numpy_matches_openpi_both_ways():
    from openpi_client import msgpack_numpy as openpi

    msg = {"actions": np.arange(14, dtype=np.float32).reshape(2, 7), "n": np.int64(3), "ok": np.bool_(True),
           "img": np.zeros((4, 5, 3), np.uint8), "prompt": "pick", "nested": {"x": [1, 2.5]}}
    for decoded in (openpi.unpackb(pr.packb(msg)), pr.unpackb(openpi.packb(msg))):
        np.testing.assert_array_equal(decoded["actions"], msg["actions"])
        assert decoded["actions"].dtype == np.float32 and decoded["img"].shape == (4, 5, 3)
        assert decoded["n"] == 3 and decoded["prompt"] == "pick" and decoded["nested"] == {"x": [1, 2.5]}


def test_decoding_refuses_objects_and_lies_and_never_unpickles():
    import msgpack

    def arr(dtype, data, shape):
        return msgpack.packb({"a": {b"__ndarray__": True, b"data": data, b"dtype": dtype, b"shape": shape}})

    with pytest.raises(pr.ProtocolError, match="not allowed"):
        pr.unpackb(arr("|O", b"\0" * 8, [1]))  # an object array would be pointers from the network
    with pytest.raises(pr.ProtocolError, match="not allowed"):
        pr.unpackb(arr("|V8", b"\0" * 8, [1]))
    with pytest.raises(pr.ProtocolError, match="does not fit"):
        pr.unpackb(arr("<f4", b"\0" * 12, [2, 7]))
    with pytest.raises(pr.ProtocolError, match="undecodable"):
        pr.unpackb(b"\xc1garbage")
    import pickle

    with pytest.raises(pr.ProtocolError):
        pr.unpackb(pickle.dumps({"actions": np.zeros((2, 7))}))  # pickle bytes are not msgpack here
    with pytest.raises(TypeError):
        pr.packb({"x": np.array([object()])})


def test_action_and_metadata_checks_say_what_was_expected():
    good = pr.check_actions({"actions": np.zeros((5, 7), np.float64), "server_timing": {}})
    assert good.shape == (5, 7) and good.dtype == np.float32
    assert pr.check_actions({"actions": np.zeros(7)}).shape == (1, 7)  # one action: a chunk of one
    for response, match in (({"actions": np.zeros((5, 8))}, r"shape \(5, 8\), expected \(K, 7\)"),
                            ({"actions": np.full((2, 7), np.nan)}, "non-finite"), ({"act": 1}, "no 'actions'"),
                            ("Traceback: boom", "server error: Traceback: boom"), ([1, 2], "expected a map")):
        with pytest.raises(pr.ProtocolError, match=match):
            pr.check_actions(response)
    assert pr.check_metadata({}) == {}
    with pytest.raises(pr.ProtocolError, match="action_dim=8, expected 7"):
        pr.check_metadata({"action_dim": 8})
    with pytest.raises(pr.ProtocolError, match="protocol 9"):
        pr.check_metadata({"dill_protocol": 9})
    with pytest.raises(pr.ProtocolError, match="image_resolution"):
        pr.check_metadata({"image_resolution": 4})


def test_observation_keys_follow_openpi_libero_and_name_every_camera():
    obs = _obs()
    msg = pr.encode_observation(obs, "pick up the red cube", reset=True)
    assert set(msg) == {"observation/image", "observation/images/main", "observation/state", "prompt", "dill/reset"}
    assert msg["observation/image"].dtype == np.uint8 and msg["observation/state"].dtype == np.float32
    back, prompt, reset = pr.decode_observation(pr.unpackb(pr.packb(msg)))
    np.testing.assert_array_equal(back.frames["main"].rgb, obs.frames["main"].rgb)
    assert prompt == "pick up the red cube" and reset and back.privileged == {}
    libero = {"observation/image": obs.frames["main"].rgb, "observation/wrist_image": obs.frames["main"].rgb,
              "observation/state": np.zeros(8), "prompt": "x"}
    assert sorted(pr.decode_observation(libero)[0].frames) == ["main", "wrist"]
    with pytest.raises(pr.ProtocolError, match="uint8 \\(H, W, 3\\)"):
        pr.decode_observation({"observation/image": np.zeros((8, 8), np.float32), "prompt": "x"})


# --- dill serve: any ChunkPolicy over the protocol ------------------------------------------------------------

def test_server_answers_openpi_client_and_survives_bad_messages_and_disconnects():
    from openpi_client.websocket_client_policy import WebsocketClientPolicy
    from websockets.sync.client import connect

    policy = _Zeros(delay=0.3)
    logs: list[str] = []
    with PolicyServer(lambda: policy, {"replan_every": 2}, port=0, log=logs.append) as server:
        assert server.host == "127.0.0.1"
        client = WebsocketClientPolicy(server.url)  # openpi's own client
        assert client.get_server_metadata()["dill_protocol"] == 1
        out = client.infer({"observation/image": np.zeros((24, 24, 3), np.uint8), "observation/state": np.zeros(8),
                            "prompt": "pick up the red cube"})
        assert out["actions"].shape == (3, 7) and out["server_timing"]["infer_ms"] >= 300
        # malformed messages: a one-line text reply each, the connection stays usable
        ws = connect(server.url, open_timeout=5)
        pr.unpackb(ws.recv(timeout=5))
        for bad, match in ((b"\xc1\xc1", "undecodable"), ("hello", "expected a binary"),
                           (pr.packb({"prompt": "x"}), "no image"), (pr.packb([1, 2]), "expected a map")):
            ws.send(bad)
            reply = ws.recv(timeout=5)
            assert isinstance(reply, str) and reply.startswith("error:") and match in reply and "\n" not in reply
        ws.send(pr.packb(pr.encode_observation(_obs(), "pick")))
        assert pr.unpackb(ws.recv(timeout=5))["actions"].shape == (3, 7)
        # a client that leaves mid-request (the policy takes 0.3 s): the server keeps serving
        ws.send(pr.packb(pr.encode_observation(_obs(), "pick")))
        ws.close()
        time.sleep(0.5)
        out = client.infer({"observation/image": np.zeros((24, 24, 3), np.uint8), "prompt": "again"})
        assert out["actions"].shape == (3, 7)
        with urllib.request.urlopen(f"http://127.0.0.1:{server.port}/healthz", timeout=5) as r:
            assert r.status == 200 and r.read() == b"OK\n"
        client._ws.close()
        # dill's client flags each episode's first request: the server resets its policy then only
        remote = RemoteChunkPolicy(server.url, 5, 5)
        resets = policy.resets
        for _ in range(2):
            remote.reset()
            remote.predict_chunk(_obs(), "pick")
            remote.predict_chunk(_obs(), "pick")
        assert policy.resets - resets == 2
        remote.close()
    assert any("undecodable" in line for line in logs) and server.errors == 4


def test_serve_a_checkpoint_matches_in_process_inference(tiny_policy, one_torch_thread):
    from openpi_client.websocket_client_policy import WebsocketClientPolicy

    from dill_cli.inference import load_policy

    make, info, resolution = checkpoint_server_parts(str(tiny_policy))
    assert resolution == 32 and info["replan_every"] == 2 and info["action_horizon"] == 4
    local = load_policy(tiny_policy)
    obs = _obs(32, seed=1)
    with PolicyServer(make, info, port=0, resolution=resolution) as server:
        client = WebsocketClientPolicy(server.url)
        meta = client.get_server_metadata()
        assert meta["image_resolution"] == 32 and meta["policy"]["variant"] == "dill"
        msg = pr.encode_observation(obs, "pick up the red cube")
        np.testing.assert_allclose(client.infer(msg)["actions"], local.predict_chunk(obs, "pick up the red cube"),
                                   rtol=1e-5, atol=1e-6)
        big = pr.encode_observation(_obs(96, seed=2), "pick up the red cube")
        assert client.infer(big)["actions"].shape == (4, 7)  # resized to the policy's 32 px by the server
        client._ws.close()
        # and dill's own client, the one `dill evaluate --policy ws://...` uses
        remote = RemoteChunkPolicy(server.url, 5, 5)
        np.testing.assert_allclose(remote.predict_chunk(obs, "pick up the red cube"),
                                   local.predict_chunk(obs, "pick up the red cube"), rtol=1e-5, atol=1e-6)
        remote.close()


def test_cli_serve_runs_loopback_and_bad_input_is_one_line(tiny_policy, tmp_path):
    import subprocess
    import sys

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "dill_cli.cli", "serve", "--policy", str(tiny_policy), "--port",
                             str(port)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=tmp_path)
    try:
        meta = probe_server(f"ws://127.0.0.1:{port}", connect_timeout=5, wait=90)
        assert meta["dill_protocol"] == 1 and meta["replan_every"] == 2
        try:
            addr = socket.gethostbyname(socket.gethostname())
        except OSError:
            addr = "127.0.0.1"
        if not addr.startswith("127."):  # another interface of this machine: not served by default
            with pytest.raises(RemoteError, match="cannot connect"):
                probe_server(f"ws://{addr}:{port}", connect_timeout=2)
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    r = run_dill("serve", "--policy", str(tmp_path / "nope.pt"), "--port", "0", cwd=tmp_path, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1 and "policy file not found" in lines[0], r.stderr


# --- dill's client against servers that misbehave ------------------------------------------------------------

def test_client_failures_are_one_line_and_bounded():
    obs = _obs()
    dead = f"ws://127.0.0.1:{free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(RemoteError, match="cannot connect"):
        RemoteChunkPolicy(dead, 2, 2).predict_chunk(obs, "x")
    with pytest.raises(RemoteError, match="cannot connect"):
        probe_server(dead, 1, wait=0.6)  # retried for 0.6 s, then given up
    with pytest.raises(RemoteError, match="expected ws://HOST:PORT"):
        RemoteChunkPolicy("ws://nohostport", 1, 1)
    assert time.perf_counter() - t0 < 10
    cases = [({0: "slow"}, "no action chunk within 0.5 s"), ({0: "nan"}, "non-finite"),
             ({0: "shape"}, r"shape \(4, 6\)"), ({0: "text"}, "server error: Traceback"),
             ({0: "drop"}, "closed the connection")]
    for faults, match in cases:
        with FaultyServer(faults, delay=1.5) as server:
            client = RemoteChunkPolicy(server.url, 2, 0.5)
            client.reset()
            t0 = time.perf_counter()
            with pytest.raises(RemoteError, match=match):
                for _ in range(3):
                    client.predict_chunk(obs, "x")
            assert time.perf_counter() - t0 < 3, match
            assert client._ws is None  # dropped: the next episode starts on a fresh connection
    with FaultyServer(metadata={"action_dim": 6}) as server:
        with pytest.raises(RemoteError, match="action_dim=6"):
            probe_server(server.url, 2)
    with FaultyServer(metadata="no metadata for you") as server:
        with pytest.raises(RemoteError, match="error instead of its metadata"):
            probe_server(server.url, 2)
    # a TCP listener that never speaks websocket: the handshake times out
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        t0 = time.perf_counter()
        with pytest.raises(RemoteError, match="handshake within 0.5 s"):
            probe_server(f"ws://127.0.0.1:{silent.getsockname()[1]}", 0.5)
        assert time.perf_counter() - t0 < 3


# --- dill evaluate --policy ws://... and py:... : closed loop in the suite, failures per episode ---------------

def _eval_cfg(tmp_path, *overrides):
    """Shortcut protocol, 2 episodes per condition (6 in all), 6 control steps each: seconds, not minutes."""
    return load_section("evaluate", SMOKE, [f"evaluate.reports_dir={tmp_path}", "evaluate.shortcut.episodes_per_condition=2",
                                            "evaluate.max_steps.pick=6", "evaluate.max_steps.point=6",
                                            "evaluate.external.response_timeout=0.5", *overrides])


def test_evaluate_remote_records_failed_episodes_and_resumes(tmp_path):
    from dill_cli.eval.evaluate import run_evaluate

    cfg = _eval_cfg(tmp_path)
    faults = {1: "nan", 2: "drop", 3: "slow", 4: "shape"}
    with FaultyServer(faults, delay=1.0) as server:
        t0 = time.perf_counter()
        m = run_evaluate(cfg, "shortcut", server.url)
        assert time.perf_counter() - t0 < 90
        assert m["run"] == f"remote_127.0.0.1_{server.port}"
        assert m["policy"]["kind"] == "remote" and m["policy"]["replan_every"] == 2  # from the server's metadata
        assert m["policy"]["metadata"]["dill_protocol"] == 1
        assert m["episodes"] == 6 and m["episodes_failed"] == 4
        failed = {(f["condition"], f["episode"]): f["error"] for f in m["failed_episodes"]}
        order = [(c, e) for c in ("in_dist", "center_ood", "counter_ood") for e in range(2)]
        assert list(failed) == order[1:5]
        for key, match in zip(order[1:5], ("non-finite", "closed the connection", "within 0.5 s", r"shape \(4, 6\)")):
            assert match in failed[key] or __import__("re").search(match, failed[key]), (key, failed[key])
        assert failed[order[2]].startswith("after 1 chunk:")  # dropped mid-episode, after its first chunk
        rows = json.loads((tmp_path / m["run"] / "shortcut_episodes.json").read_text())
        assert [("error" in r) for r in rows] == [False, True, True, True, True, False]
        assert rows[0]["steps"] == 6 and rows[5]["steps"] == 6
        # the rates count the episodes that ran: in_dist has one (episode 0), counter_ood one (episode 1)
        assert m["conditions"]["in_dist"]["episodes"] == 1 and m["conditions"]["counter_ood"]["episodes"] == 1
        assert "center_ood" not in m["conditions"]
        from dill_cli.sim.suites.colour import SUITE_TASKS

        assert set(server.prompts) <= {t.instruction for t in SUITE_TASKS}  # the instruction rides as "prompt"
        # the server is fixed: --resume runs the four failed episodes only
        server.faults.clear()
        before = server.episode
        m2 = run_evaluate(cfg, "shortcut", server.url, resume=True)
        assert server.episode - before == 4 and m2["resumed_episodes"] == 2
        assert m2["episodes_failed"] == 0 and m2["failed_episodes"] == []
        assert sum(c["episodes"] for c in m2["conditions"].values()) == 6
        assert not (tmp_path / m["run"] / "shortcut_episodes.partial.jsonl").exists()
        m3 = run_evaluate(cfg, "shortcut", server.url, resume=True)  # nothing left to run
        assert server.episode - before == 4 and m3["resumed_episodes"] == 6


def test_evaluate_against_an_openpi_style_server(tmp_path):
    """openpi's server loop and serialiser, empty metadata: dill sends only openpi's LIBERO keys,
    executes each 10-step chunk whole (nothing says otherwise) at evaluate.resolution."""
    from dill_cli.eval.evaluate import run_evaluate

    cfg = _eval_cfg(tmp_path, "evaluate.shortcut.episodes_per_condition=1", "evaluate.max_steps.pick=12",
                    "evaluate.max_steps.point=12")
    with OpenpiStyleServer(horizon=10) as server:
        m = run_evaluate(cfg, "shortcut", server.url)
    assert m["episodes_failed"] == 0, m["failed_episodes"]
    assert m["policy"]["replan_every"] == "whole chunk" and m["policy"]["resolution"] == 64
    assert server.shapes == {((64, 64, 3), (15,), str)}
    assert server.calls == 3 * 2  # 12 steps per episode, a 10-step chunk each time


def test_evaluate_remote_server_not_there_is_one_line(tmp_path):
    dead = f"ws://127.0.0.1:{free_port()}"
    r = run_dill("evaluate", "--protocol", "shortcut", "--policy", dead, "--params", str(SMOKE),
                 "--set", f"evaluate.reports_dir={tmp_path}", "--set", "evaluate.external.wait_for_server=0.5",
                 cwd=tmp_path, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1 and "cannot connect" in lines[0] and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())


PLUGIN = textwrap.dedent('''
    """A plug-in policy written outside dill: it only imports numpy."""
    import numpy as np

    class Policy:
        interface_version = 1
        replan_every = 3
        resolution = 32

        def __init__(self, fail_on=None):
            self.fail_on, self.episodes, self.seen = fail_on, -1, []

        def reset(self):
            self.episodes += 1

        def predict_chunk(self, observation, instruction):
            (frame,) = observation.frames.values()
            self.seen.append((frame.rgb.shape, int(frame.seg.max()), dict(observation.privileged)))
            if self.episodes == self.fail_on:
                raise RuntimeError("my policy broke")
            return np.zeros((4, 7), np.float32)

    LAST = []

    def make_policy():
        LAST.append(Policy(fail_on=1))
        return LAST[-1]

    def not_a_policy():
        return object()

    def newer():
        p = Policy()
        p.interface_version = 99
        return p
''')


def test_evaluate_plugin_in_process_with_a_failing_episode(tmp_path, monkeypatch):
    from dill_cli.eval.evaluate import run_evaluate
    from dill_cli.remote import plugin

    (tmp_path / "mypolicy.py").write_text(PLUGIN)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    plugin.close_plugins()
    cfg = _eval_cfg(tmp_path)
    m = run_evaluate(cfg, "shortcut", "py:mypolicy:make_policy")
    assert m["run"] == "py_mypolicy_make_policy" and m["policy"]["interface_version"] == 1
    assert m["policy"]["replan_every"] == 3 and m["policy"]["resolution"] == 32
    assert m["episodes_failed"] == 1
    assert m["failed_episodes"][0]["episode"] == 1 and "RuntimeError: my policy broke" in m["failed_episodes"][0]["error"]
    import mypolicy

    seen = mypolicy.LAST[-1].seen
    assert {s[0] for s in seen} == {(32, 32, 3)} and {s[1] for s in seen} == {0} and all(s[2] == {} for s in seen)
    # a .py path works too, and bad plug-ins are one line each
    m = run_evaluate(cfg, "shortcut", f"py:{tmp_path / 'mypolicy.py'}:make_policy", run="by_path")
    assert m["episodes"] == 6
    for arg, match in (("py:nomodule_xyz:make", "cannot import nomodule_xyz"), ("py:mypolicy:nothing", "no callable"),
                       ("py:mypolicy:not_a_policy", "lacks reset"), ("py:mypolicy:newer", "interface version 99"),
                       ("py:mypolicy", "expected py:MODULE:FACTORY")):
        with pytest.raises(DataError, match=match):
            run_evaluate(cfg, "shortcut", arg)
    plugin.close_plugins()


def test_each_worker_holds_its_own_connection(tmp_path):
    """Two evaluation workers through the real CLI (spawned processes), one connection each."""
    logs: list[str] = []
    with PolicyServer(_Zeros, {"replan_every": 3}, port=0, log=logs.append) as server:
        r = run_dill("evaluate", "--protocol", "shortcut", "--policy", server.url, "--run", "two", "--params", str(SMOKE),
                     *[a for o in (f"evaluate.reports_dir={tmp_path}", "evaluate.workers=2", "evaluate.max_steps.pick=3",
                                   "evaluate.max_steps.point=3", "evaluate.shortcut.episodes_per_condition=2")
                       for a in ("--set", o)], cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads((tmp_path / "two" / "shortcut.json").read_text())
    assert m["episodes"] == 6 and m["episodes_failed"] == 0
    peers = {line.split(": ")[0] for line in logs if line.endswith(": connected")}
    assert len(peers) == 3  # the main process's metadata check, then one connection per worker


def test_cli_reports_failed_episodes_in_one_line_after_the_table(tmp_path):
    """Robustness with its Original episode failing: the table still prints, the rates that need
    Original read "—", and the failure is one line with a non-zero exit (files written)."""
    with FaultyServer({0: "nan"}) as server:
        r = run_dill("evaluate", "--protocol", "robustness", "--policy", server.url, "--run", "flaky", "--params",
                     str(SMOKE), *[a for o in (f"evaluate.reports_dir={tmp_path}", "evaluate.max_steps.pick=4",
                                               "evaluate.max_steps.point=4",
                                               "evaluate.robustness.episodes_per_condition=1") for a in ("--set", o)],
                     cwd=tmp_path, timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("robustness")]
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(lines) == 1 and "1 of 5 episodes failed" in lines[0] and "--resume" in lines[0], r.stderr
    assert "Original" in r.stdout and "Camera" in r.stdout
    m = json.loads((tmp_path / "flaky" / "robustness.json").read_text())
    assert m["summary"] == {} and m["failed_episodes"][0]["condition"] == "original"
    assert "non-finite" in m["failed_episodes"][0]["error"] and len(m["conditions"]) == 4
