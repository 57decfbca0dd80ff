"""Compare two shortcut audits of one policy episode by episode (in-process vs through ``dill serve``).

    python compare_audits.py IN_PROCESS_EPISODES.json SERVED_EPISODES.json OUT.json

Both files are ``dill evaluate``'s ``shortcut_episodes.json``. Episodes are matched by (condition,
episode): an episode's initial state and camera depend only on those and ``evaluate.seed``, so the
served audit may run fewer episodes per condition than the in-process one. Every recorded outcome
of a served episode (success, what it went for, the stage reached, its step count, ...) must be
the in-process one's; only wall times may differ. Exit code 0 when every served episode matches,
1 otherwise (the differences are printed and written to OUT.json). Standard library only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

#: per-episode keys that measure time, not behaviour
TIMING = {"seconds", "latency_ms", "chunk_seconds"}


def compare(in_process: list[dict], served: list[dict]) -> dict:
    """{episodes, matching, differences: [{condition, episode, key, in_process, served}]}: every served
    episode against the in-process episode of the same condition and index."""
    by_key = {(e["condition"], e["episode"]): e for e in in_process}
    diffs, matching = [], 0
    for y in served:
        where = {"condition": y["condition"], "episode": y["episode"]}
        x = by_key.get((y["condition"], y["episode"]))
        if x is None:
            diffs.append({**where, "key": None, "in_process": None, "served": "not in the in-process audit"})
            continue
        bad = [{**where, "key": k, "in_process": x.get(k), "served": y.get(k)}
               for k in sorted((set(x) | set(y)) - TIMING) if x.get(k) != y.get(k)]
        diffs += bad
        matching += not bad
    return {"episodes": len(served), "matching": matching, "differences": diffs}


if __name__ == "__main__":
    if len(sys.argv) != 4:
        raise SystemExit("usage: python compare_audits.py IN_PROCESS_EPISODES.json SERVED_EPISODES.json OUT.json")
    result = compare(json.loads(Path(sys.argv[1]).read_text()), json.loads(Path(sys.argv[2]).read_text()))
    Path(sys.argv[3]).write_text(json.dumps(result, indent=2) + "\n")
    print(f"served vs in-process: {result['matching']} of {result['episodes']} served episodes identical; "
          f"{len(result['differences'])} differences; wrote {sys.argv[3]}")
    sys.exit(0 if not result["differences"] else 1)
