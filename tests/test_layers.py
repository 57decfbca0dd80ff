"""The layering that docs/architecture.md promises, checked on the source (``ast``; nothing is imported)."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "scripts"))
from import_graph import LAYERS, back_edges, circles, graph, layer, top_level_parts, unlayered  # noqa: E402 - the one table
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


def test_every_part_of_the_package_is_on_a_layer() -> None:
    """LAYERS (scripts/import_graph.py) is the one table of layers: every module and package directly under
    dill_cli/ is in it (a new one must be placed), and it names nothing that is gone."""
    parts = top_level_parts(REPO)
    assert not parts - set(LAYERS), f"top-level parts of dill_cli on no layer of LAYERS: {sorted(parts - set(LAYERS))}"
    assert not set(LAYERS) - parts, f"LAYERS names parts that dill_cli no longer has: {sorted(set(LAYERS) - parts)}"
    assert not unlayered(graph(REPO))


def test_no_import_circles_and_no_upward_imports() -> None:
    """docs/architecture.md's one-way layering (scripts/import_graph.py): no import circles, and no module imports
    a layer above its own, not even inside a function or under ``if TYPE_CHECKING:``."""
    g = graph(REPO)
    assert not circles(g), f"import circles in dill_cli: {circles(g)}"
    assert not back_edges(g), f"imports up the layering: {back_edges(g)}"


def test_transforms_is_a_leaf_library() -> None:
    """transforms/ imports only itself and the bottom modules, and of those not config: the domain transforms
    know no episode store, simulator or params section (the augment stage that drives them is data/augment.py)."""
    g = graph(REPO)
    bad = sorted((a, b, kind) for a, deps in g.items() if a.startswith("dill_cli.transforms")
                 for b, kind in deps.items()
                 if not b.startswith("dill_cli.transforms") and (layer(b) != 0 or b == "dill_cli.config"))
    assert not bad, f"transforms/ imports beyond the bottom modules: {bad}"


def test_graph_counts_type_checking_and_function_level_imports(tmp_path: Path) -> None:
    """The analysis itself, on a toy package: an import under ``if TYPE_CHECKING:`` or inside a function is an
    edge (kind ``typing`` / ``lazy``), so it makes circles and back-edges; a part missing from LAYERS is reported."""
    files = {
        "dill_cli/__init__.py": "",
        "dill_cli/errors.py": "",
        "dill_cli/unplaced.py": "",
        "dill_cli/data/__init__.py": "",
        "dill_cli/data/a.py": ("from typing import TYPE_CHECKING\nfrom dill_cli.errors import E\n"
                               "if TYPE_CHECKING:\n    from dill_cli.train.b import B\n"),
        "dill_cli/data/c.py": "def f():\n    from dill_cli.train import b\n",
        "dill_cli/train/__init__.py": "",
        "dill_cli/train/b.py": "from dill_cli.data.a import A\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    g = graph(tmp_path)
    assert g["dill_cli.data.a"] == {"dill_cli.errors": "module", "dill_cli.train.b": "typing"}
    assert g["dill_cli.data.c"] == {"dill_cli.train.b": "lazy"}
    assert circles(g) == [["dill_cli.data.a", "dill_cli.train.b"]]
    assert back_edges(g) == [("dill_cli.data.a", "dill_cli.train.b", "typing"),
                             ("dill_cli.data.c", "dill_cli.train.b", "lazy")]
    assert unlayered(g) == ["dill_cli.unplaced"]
