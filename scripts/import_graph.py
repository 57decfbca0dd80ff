#!/usr/bin/env python3
"""The import graph of ``dill_cli``, from the source (``ast``; nothing is imported).

Prints the import circles (strongly connected components of more than one module) and the
back-edges: imports that point up the layering of docs/architecture.md, where the bottom modules
(config, errors, atomic, console, interface, losses, names, parallel, digest, checkpoints, devices)
import nothing above them and the rest follow
``transforms -> sim -> data/formats -> models/train/inference -> eval/probe/remote -> report -> cli``
(a module may import its own layer and the layers before it). Every top-level part of the package
must be in :data:`LAYERS` (the parts that are not are printed as ``unlayered``). Function-level
imports count (marked ``lazy``) and so do imports under ``if TYPE_CHECKING:`` (marked ``typing``):
they never run, but they still tie the modules together (a type from a higher layer is knowledge of
that layer).

    python scripts/import_graph.py            # summary, circles, back-edges
    python scripts/import_graph.py --counts   # one line: modules (unlayered), imports, circles, back-edges
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "dill_cli"
#: layer of each top-level part of the package (docs/architecture.md): every module and package directly
#: under dill_cli/, and ``__init__`` for the package's own ``__init__.py``; the bottom modules are layer 0
LAYERS = {"__init__": 0, "config": 0, "console": 0, "errors": 0, "atomic": 0, "interface": 0, "losses": 0, "names": 0,
          "parallel": 0, "digest": 0, "checkpoints": 0, "devices": 0,
          "transforms": 1, "sim": 2, "data": 3, "formats": 3, "models": 4, "train": 4, "inference": 4,
          "eval": 5, "probe": 5, "remote": 5, "report": 6, "cli": 7}
#: how a module imports another, strongest first: at module level, only inside functions, only for type checkers
KINDS = ("module", "lazy", "typing")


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


def top_level_parts(root: Path = REPO) -> set[str]:
    """The modules and packages directly under the package (``__init__`` for its own ``__init__.py``)."""
    base = root / PACKAGE
    return ({p.stem for p in base.glob("*.py")} | {p.parent.name for p in base.glob("*/__init__.py")})


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")


def imports(path: Path, module: str, root: Path = REPO) -> dict[str, str]:
    """The package modules that ``module`` imports: name -> kind (:data:`KINDS`): ``module`` when
    an import of it runs at module level, else ``lazy`` when one runs inside a function, else
    ``typing`` (only under ``if TYPE_CHECKING:``, which never runs but still ties the modules).

    ``from a import b`` is an edge to ``a.b`` when that is a module, else to ``a``."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    found: dict[str, str] = {}

    def visit(node: ast.AST, kind: str) -> None:
        if _type_checking(node):
            for n in node.body:
                visit(n, "typing")
            for n in node.orelse:
                visit(n, kind)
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
                found[t] = min(found.get(t, kind), kind, key=KINDS.index)
        inner = "lazy" if kind == "module" and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                                  ast.Lambda)) else kind
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, "module")
    return found


def graph(root: Path = REPO) -> dict[str, dict[str, str]]:
    """module -> {imported module: kind}."""
    return {m: imports(p, m, root) for m, p in modules(root).items()}


def part(module: str) -> str:
    """The top-level part of the package that a module belongs to (``__init__`` for the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def layer(module: str) -> int | None:
    """The layer of a module (:data:`LAYERS`), None when its top-level part is on no layer."""
    return LAYERS.get(part(module))


def unlayered(g: dict[str, dict[str, str]]) -> list[str]:
    """The modules whose top-level part is missing from :data:`LAYERS`."""
    return sorted(m for m in g if layer(m) is None)


def circles(g: dict[str, dict[str, str]]) -> list[list[str]]:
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


def back_edges(g: dict[str, dict[str, str]]) -> list[tuple[str, str, str]]:
    """Imports from a lower layer into a higher one: (importer, imported, kind). Modules on no layer
    are left out here (:func:`unlayered` lists them)."""
    return sorted((a, b, kind) for a, deps in g.items() for b, kind in deps.items()
                  if layer(a) is not None and layer(b) is not None and layer(a) < layer(b))


def _short(m: str) -> str:
    return m[len(PACKAGE) + 1:] if m.startswith(PACKAGE + ".") else m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", action="store_true", help="print one summary line only")
    args = ap.parse_args(argv)
    g = graph()
    circ, back, loose = circles(g), back_edges(g), unlayered(g)
    edges = sum(len(d) for d in g.values())
    typing_only = sum(1 for d in g.values() for kind in d.values() if kind == "typing")
    in_circles = sum(len(c) for c in circ)
    print(f"modules {len(g)} ({len(loose)} unlayered), imports {edges} ({typing_only} for type checking only), "
          f"circles {len(circ)} ({in_circles} modules), back-edges {len(back)} "
          f"({sum(1 for *_, kind in back if kind == 'module')} at module level)")
    if args.counts:
        return 0
    if loose:
        print("\nunlayered (their top-level part is not in LAYERS):")
        for m in loose:
            print(f"  {_short(m)}")
    print("\ncircles:")
    for c in circ:
        print("  " + " <-> ".join(_short(m) for m in c))
    print("\nback-edges (importer -> imported, layer numbers):")
    for a, b, kind in back:
        print(f"  {_short(a)} ({layer(a)}) -> {_short(b)} ({layer(b)}){'' if kind == 'module' else '  ' + kind}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
