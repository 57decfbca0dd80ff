"""The layering that docs/architecture.md promises, checked on the source (``ast``; nothing is imported)."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
from test_dvc_deps import import_closure  # noqa: E402 - the one closure analysis, shared with the dvc.yaml test


def _closure(module: str) -> set[str]:
    return {str(p.resolve().relative_to(REPO.resolve())) for p in import_closure({module})}


def test_inference_side_loads_no_training_code() -> None:
    """eval, probe, remote and report load policies through dill_cli.inference: it must not drag in the
    trainers or the training-data pipeline (nor make their stages depend on that code)."""
    reached = _closure("dill_cli.inference")
    assert "dill_cli/data/action_stats.py" in reached
    heavy = sorted(f for f in reached if f.startswith(("dill_cli/train/", "dill_cli/eval/", "dill_cli/probe/",
                                                       "dill_cli/sim/")))
    assert not heavy, f"dill_cli.inference reaches {heavy}"


def test_no_import_circles_and_no_upward_imports() -> None:
    """docs/architecture.md's one-way layering (scripts/import_graph.py): no import circles, and no module imports
    a layer above its own, not even inside a function."""
    sys.path.insert(0, str(REPO / "scripts"))
    from import_graph import back_edges, circles, graph

    g = graph(REPO)
    assert not circles(g), f"import circles in dill_cli: {circles(g)}"
    assert not back_edges(g), f"imports up the layering: {back_edges(g)}"
