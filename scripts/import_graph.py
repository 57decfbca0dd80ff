#!/usr/bin/env python3
"""The import graph of ``dill_cli``, from the source (``ast``; nothing is imported).

Prints the import circles (strongly connected components of more than one module) and the
back-edges: imports that point up the layering of docs/architecture.md, where the bottom modules
(config, errors, atomic, interface, losses, names, parallel, digest, checkpoints, devices)
import nothing above them and the rest follow
``sim -> data/formats -> transforms -> models/train/inference -> eval/probe/remote -> report -> cli``
(a module may import its own layer and the layers before it). Function-level imports count
(they are marked ``lazy``): they still tie the modules together.

    python scripts/import_graph.py            # summary, circles, back-edges
    python scripts/import_graph.py --counts   # one line: modules, edges, circles, back-edges
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "dill_cli"
#: layer of each top-level part of the package (docs/architecture.md); the bottom modules are layer 0
LAYERS = {"sim": 1, "data": 2, "formats": 2, "transforms": 3, "models": 4, "train": 4, "inference": 4,
          "eval": 5, "probe": 5, "remote": 5, "report": 6, "cli": 7}


def module_file(module: str, root: Path = REPO) -> Path | None:
    """The source file of a dotted module name under ``root``, or None."""
    base = root.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def modules(root: Path = REPO) -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    out = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")


def imports(path: Path, module: str, root: Path = REPO) -> dict[str, bool]:
    """The package modules that ``module`` imports: name -> True when only inside functions (lazy).

    ``from a import b`` is an edge to ``a.b`` when that is a module, else to ``a``; imports
    under ``if TYPE_CHECKING:`` are left out (they never run)."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    found: dict[str, bool] = {}

    def visit(node: ast.AST, lazy: bool) -> None:
        if _type_checking(node):
            for n in node.orelse:
                visit(n, lazy)
            return
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            subs = [f"{mod}.{a.name}" for a in node.names if module_file(f"{mod}.{a.name}", root)]
            targets = subs if len(subs) == len(node.names) else [mod, *subs]
        for t in targets:
            if (t == PACKAGE or t.startswith(PACKAGE + ".")) and module_file(t, root) and t != module:
                found[t] = found.get(t, True) and lazy
        inner = lazy or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return found


def graph(root: Path = REPO) -> dict[str, dict[str, bool]]:
    """module -> {imported module: lazy}."""
    return {m: imports(p, m, root) for m, p in modules(root).items()}


def layer(module: str) -> int:
    """The layer of a module (0: the bottom modules at the package's top level)."""
    parts = module.split(".")
    return LAYERS.get(parts[1], 0) if len(parts) > 1 else 0


def circles(g: dict[str, dict[str, bool]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    sys.setrecursionlimit(10000)

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, {}):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            strong(v)
    return sorted(out)


def back_edges(g: dict[str, dict[str, bool]]) -> list[tuple[str, str, bool]]:
    """Imports from a lower layer into a higher one: (importer, imported, lazy)."""
    return sorted((a, b, lazy) for a, deps in g.items() for b, lazy in deps.items() if layer(a) < layer(b))


def _short(m: str) -> str:
    return m[len(PACKAGE) + 1:] if m.startswith(PACKAGE + ".") else m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", action="store_true", help="print one summary line only")
    args = ap.parse_args(argv)
    g = graph()
    circ, back = circles(g), back_edges(g)
    edges = sum(len(d) for d in g.values())
    in_circles = sum(len(c) for c in circ)
    print(f"modules {len(g)}, imports {edges}, circles {len(circ)} ({in_circles} modules), back-edges {len(back)} "
          f"({sum(1 for *_, lazy in back if not lazy)} at module level)")
    if args.counts:
        return 0
    print("\ncircles:")
    for c in circ:
        print("  " + " <-> ".join(_short(m) for m in c))
    print("\nback-edges (importer -> imported, layer numbers):")
    for a, b, lazy in back:
        print(f"  {_short(a)} ({layer(a)}) -> {_short(b)} ({layer(b)}){'  lazy' if lazy else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
