"""The worked example (examples/external_policy, docs/remote.md) end to end, on a tiny budget."""

from __future__ import annotations

import json
import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from conftest import REPO, SMOKE
from remote_helpers import free_port


def test_external_policy_example_runs_both_ways(tmp_path):
    env = dict(os.environ, WORK=str(tmp_path), PARAMS=str(SMOKE), PORT=str(free_port()), PYTHON=sys.executable,
               DILL=f"{sys.executable} -m dill_cli.cli", PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               SET=" ".join(f"--set {o}" for o in ("evaluate.max_steps.pick=6", "evaluate.max_steps.point=6",
                                                    "evaluate.shortcut.episodes_per_condition=1",
                                                    "evaluate.robustness.episodes_per_condition=1")))
    r = subprocess.run(["bash", str(REPO / "examples" / "external_policy" / "run.sh")], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "trained on" in r.stdout
    reports = tmp_path / "reports"
    for protocol, episodes in (("shortcut", 3), ("robustness", 5)):
        rows = {}
        for run in ("ridge_py", "ridge_ws"):
            m = json.loads((reports / run / f"{protocol}.json").read_text())
            assert m["episodes"] == episodes and m["episodes_failed"] == 0, m["failed_episodes"]
            assert m["policy"]["resolution"] == 32 and m["policy"]["replan_every"] == 2
            rows[run] = [(e["condition"], e["executed"], e["steps"])
                         for e in json.loads((reports / run / f"{protocol}_episodes.json").read_text())]
        assert rows["ridge_py"] == rows["ridge_ws"]  # the same policy in-process and through the server
    assert json.loads((reports / "ridge_ws" / "shortcut.json").read_text())["policy"]["kind"] == "remote"
    assert "connected" in (tmp_path / "serve.log").read_text()
