"""What a policy server costs: per-chunk round trip over loopback against in-process inference,
and evaluation episodes/s through the server against in-process, for the same checkpoint.

Builds a random-weight checkpoint of the ``params.yaml`` policy architecture at
``collect.resolution`` (or takes ``--policy PATH``), serves it with ``dill serve`` in a separate
process (one torch thread, as an evaluation worker has) and measures

* ``in_process_ms`` — median ``LoadedPolicy.predict_chunk`` wall time, one torch thread;
* ``round_trip_ms`` — median ``RemoteChunkPolicy.predict_chunk`` wall time (encode, send over
  127.0.0.1, server decode + inference + encode, receive, validate); the ratio of the two;
* episodes/s of ``dill evaluate``'s shortcut protocol (one worker, ``--episodes`` per condition,
  ``--steps`` control steps each) with ``--policy PATH`` and with ``--policy ws://...``.

    python benchmarks/bench_remote.py [--calls 300] [--episodes 2] [--steps 20] [--json reports/remote_bench.json]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("MUJOCO_GL", "egl")


def _checkpoint(out: Path, params: str) -> Path:
    import numpy as np
    import torch

    from dill_cli.config import load_section
    from dill_cli.data.action_stats import ActionStats
    from dill_cli.inference import save_policy
    from dill_cli.models.policy import build_policy
    from dill_cli.models.tokenizer import Tokenizer
    from dill_cli.sim.suites.colour import SUITE_TASKS

    torch.manual_seed(0)
    model_cfg = load_section("policy", params)
    tok = Tokenizer.build([t.instruction for t in SUITE_TASKS], max_len=model_cfg.max_text_len)
    model = build_policy(model_cfg, tok.vocab_size)
    stats = ActionStats.from_actions(np.random.default_rng(0).normal(size=(64, 7)) * 0.01)
    path = out / "bench" / "policy.pt"
    save_policy(path, model, tok, stats, variant="bench", stage="finetune", split="confounded",
                resolution=load_section("collect", params).resolution, replan_every=2)
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", help="a dill checkpoint (default: a random one of params.yaml's architecture)")
    ap.add_argument("--params", default=str(REPO / "params.yaml"))
    ap.add_argument("--calls", type=int, default=300)
    ap.add_argument("--episodes", type=int, default=2, help="shortcut episodes per condition")
    ap.add_argument("--steps", type=int, default=20, help="control steps per episode")
    ap.add_argument("--json", help="also write the numbers here")
    args = ap.parse_args()

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from dill_cli.config import load_section
    from dill_cli.eval.evaluate import run_evaluate
    from dill_cli.interface import Frame, Observation
    from dill_cli.remote.client import RemoteChunkPolicy, probe_server
    from dill_cli.inference import load_policy

    tmp = Path(tempfile.mkdtemp(prefix="bench_remote_"))
    path = Path(args.policy) if args.policy else _checkpoint(tmp, args.params)
    local = load_policy(path)
    res = local.resolution or 64
    rng = np.random.default_rng(0)
    obs = Observation({"main": Frame(rng.integers(0, 256, (res, res, 3), dtype=np.uint8), np.zeros((res, res), np.uint8))},
                      rng.normal(size=15).astype(np.float32))
    instruction = "pick up the red cube"

    def timed(fn, n: int, into: list) -> None:
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            into.append(time.perf_counter() - t0)

    port = _free_port()
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    server = subprocess.Popen([sys.executable, "-m", "dill_cli.cli", "serve", "--policy", str(path), "--port", str(port)],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"ws://127.0.0.1:{port}"
    try:
        probe_server(url, 10, wait=120)
        remote = RemoteChunkPolicy(url, 10, 30)
        np.testing.assert_allclose(remote.predict_chunk(obs, instruction), local.predict_chunk(obs, instruction),
                                   rtol=1e-4, atol=1e-5)
        # interleaved blocks, so that the other load of a shared machine hits both alike
        fns = {"local": lambda: local.predict_chunk(obs, instruction), "remote": lambda: remote.predict_chunk(obs, instruction)}
        times: dict[str, list] = {"local": [], "remote": []}
        for name, fn in fns.items():
            timed(fn, 10, [])  # warm-up
        for _ in range(5):
            for name, fn in fns.items():
                timed(fn, max(1, args.calls // 5), times[name])
        in_process = statistics.median(times["local"]) * 1000.0
        round_trip = statistics.median(times["remote"]) * 1000.0
        remote.close()
        sets = [f"evaluate.reports_dir={tmp / 'reports'}", "evaluate.workers=1",
                f"evaluate.shortcut.episodes_per_condition={args.episodes}",
                f"evaluate.max_steps.pick={args.steps}", f"evaluate.max_steps.point={args.steps}"]
        cfg = load_section("evaluate", args.params, sets)
        rates = {}
        run_evaluate(load_section("evaluate", args.params, sets[:2] + ["evaluate.shortcut.episodes_per_condition=1",
                                                                        "evaluate.max_steps.pick=2",
                                                                        "evaluate.max_steps.point=2"]),
                     "shortcut", str(path), run="warmup")  # first-use costs (imports, shaders) paid by neither
        for name, pol in (("in_process", str(path)), ("server", url)):
            t0 = time.perf_counter()
            m = run_evaluate(cfg, "shortcut", pol, run=name)
            rates[name] = {"episodes": m["episodes"], "seconds": time.perf_counter() - t0,
                           "episodes_per_s": m["episodes"] / (time.perf_counter() - t0), "latency_ms": m["latency_ms"],
                           "failed": m["episodes_failed"]}
    finally:
        server.terminate()
        server.wait(timeout=30)
    out = {"resolution": res, "calls": args.calls, "in_process_ms": in_process, "round_trip_ms": round_trip,
           "ratio": round_trip / in_process, "overhead_ms": round_trip - in_process, "evaluate": rates,
           "torch": torch.__version__, "cpus": os.cpu_count()}
    print(f"per chunk ({res}x{res} image, one torch thread): in-process {in_process:.2f} ms, round trip over "
          f"loopback {round_trip:.2f} ms -> ratio {out['ratio']:.2f} (+{out['overhead_ms']:.2f} ms)")
    for name, r in rates.items():
        print(f"dill evaluate shortcut, {name:10s}: {r['episodes']} episodes x <= {args.steps} steps in "
              f"{r['seconds']:.1f} s = {r['episodes_per_s']:.2f} episodes/s (median chunk {r['latency_ms']:.2f} ms)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
