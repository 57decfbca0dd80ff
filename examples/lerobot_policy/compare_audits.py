"""Compare two shortcut audits of one policy episode by episode (in-process vs through ``dill serve``).

    python compare_audits.py IN_PROCESS_EPISODES.json SERVED_EPISODES.json OUT.json

Both files are ``dill evaluate``'s ``shortcut_episodes.json``. Every recorded outcome of an episode
(success, what it went for, the stage reached, its step count, ...) must be the same; only wall
times may differ. Exit code 0 when every episode matches, 1 otherwise (the differences are printed
and written to OUT.json). Standard library only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

#: per-episode keys that measure time, not behaviour
TIMING = {"seconds", "latency_ms", "chunk_seconds"}


def compare(a: list[dict], b: list[dict]) -> dict:
    """{episodes, matching, differences: [{index, key, in_process, served}]} of two episode lists."""
    diffs = []
    if len(a) != len(b):
        diffs.append({"index": None, "key": "episodes", "in_process": len(a), "served": len(b)})
    for i, (x, y) in enumerate(zip(a, b)):
        for key in sorted((set(x) | set(y)) - TIMING):
            if x.get(key) != y.get(key):
                diffs.append({"index": i, "key": key, "in_process": x.get(key), "served": y.get(key)})
    bad = {d["index"] for d in diffs}
    return {"episodes": min(len(a), len(b)), "matching": sum(1 for i in range(min(len(a), len(b))) if i not in bad),
            "differences": diffs}


if __name__ == "__main__":
    if len(sys.argv) != 4:
        raise SystemExit("usage: python compare_audits.py IN_PROCESS_EPISODES.json SERVED_EPISODES.json OUT.json")
    result = compare(json.loads(Path(sys.argv[1]).read_text()), json.loads(Path(sys.argv[2]).read_text()))
    Path(sys.argv[3]).write_text(json.dumps(result, indent=2) + "\n")
    print(f"served vs in-process: {result['matching']} of {result['episodes']} episodes identical; "
          f"{len(result['differences'])} differences; wrote {sys.argv[3]}")
    sys.exit(0 if not result["differences"] else 1)
