"""Every ``dvc.yaml`` stage lists the code it runs in its ``deps``.

A stage whose ``deps`` miss a module it imports is not re-run when that module changes:
``dvc repro`` then reports a stale result as up to date. This test derives each stage's
import closure statically (``ast``, no imports executed, so it needs no simulator) and
fails when a reached file is not covered by a dep path (the file itself or a directory
above it).

The closure of ``dill <command> ...`` is: ``dill_cli/cli.py`` and its module-level imports,
the imports inside the command's function and inside the ``cli.py`` helpers it calls, and
from there every ``dill_cli`` import of every reached module (module level, function level,
and module names written as strings for ``importlib``), plus the ``__init__.py`` of every
package on the way (Python runs them on import). It over-approximates on purpose: a
function-level import counts even if the stage never calls that function. The branches
it knows about are the ``probe`` command's ``--repr task|domain`` on pairs, ``--repr final`` and
``--on suite`` (``BRANCHES``).

Each command's summary table lives beside its stage (``dill_cli/<package>/<stage module>_summary.py``),
not in cli.py, which every stage depends on: a stage's deps cover its own summary module and no
other stage's (``test_stage_deps_cover_only_its_own_summary``).
"""

from __future__ import annotations

import ast
import functools
import itertools
import re
import shlex
from pathlib import Path

import sys

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
from import_graph import module_file  # noqa: E402 - the one module-to-file lookup, shared with the graph script
PACKAGE = "dill_cli"
CLI = f"{PACKAGE}.cli"
#: imports only for type checkers: never run
_TYPE_CHECKING = {"TYPE_CHECKING", "typing.TYPE_CHECKING"}
#: cli.py helpers that a command calls only for some arguments: helper -> predicate on the
#: stage's argument list (True: the stage reaches the helper)
BRANCHES = {
    "_probe_pairs": lambda args: (_option(args, "--repr") or "task") in ("task", "domain")
    and _option(args, "--on") in (None, "pairs"),
    "_probe_final": lambda args: _option(args, "--repr") == "final" and _option(args, "--on") != "suite",
    "_probe_suite": lambda args: _option(args, "--on") == "suite" or _option(args, "--repr") == "state",
}
_MODULE_STRING = re.compile(rf"^{PACKAGE}(\.[A-Za-z_][A-Za-z0-9_]*)+$")


def _option(args: list[str], name: str) -> str | None:
    """The value of ``--name value`` or ``--name=value`` in ``args`` (None when absent)."""
    for i, a in enumerate(args):
        if a == name and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(name + "="):
            return a.split("=", 1)[1]
    return None


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return ast.unparse(test) in _TYPE_CHECKING


def _walk_runtime(node: ast.AST):
    """``ast.walk`` that skips the bodies of ``if TYPE_CHECKING:`` blocks."""
    todo = [node]
    while todo:
        n = todo.pop()
        yield n
        if isinstance(n, ast.If) and _is_type_checking(n.test):
            todo.extend(n.orelse)
            continue
        todo.extend(ast.iter_child_nodes(n))


def imported_modules(node: ast.AST, current: str, is_package: bool, root: Path = REPO) -> set[str]:
    """The ``dill_cli`` modules that the code under ``node`` (of module ``current``) imports,
    at any depth: ``import a.b``, ``from a import b`` (``a.b`` when it is a module, else ``a``),
    relative imports, and dotted ``dill_cli.*`` strings naming an existing module (importlib)."""
    found: set[str] = set()
    for n in _walk_runtime(node):
        if isinstance(n, ast.Import):
            found.update(a.name for a in n.names)
        elif isinstance(n, ast.ImportFrom):
            if n.level:
                base = current.split(".") if is_package else current.split(".")[:-1]
                base = base[: len(base) - (n.level - 1)]
                target = ".".join(base + ([n.module] if n.module else []))
            else:
                target = n.module or ""
            found.add(target)
            found.update(f"{target}.{a.name}" for a in n.names if module_file(f"{target}.{a.name}", root))
        elif isinstance(n, ast.Constant) and isinstance(n.value, str) and _MODULE_STRING.match(n.value):
            if module_file(n.value, root):
                found.add(n.value)
    return {m for m in found if (m == PACKAGE or m.startswith(PACKAGE + ".")) and module_file(m, root)}


def _with_parents(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


@functools.lru_cache(maxsize=None)
def _module_imports(path: Path, module: str, root: Path) -> frozenset[str]:
    """The dill_cli imports of one module file (parsed once per test session: every stage reuses them)."""
    tree = ast.parse(path.read_text(), str(path))
    return frozenset(imported_modules(tree, module, path.name == "__init__.py", root))


def import_closure(start: set[str], root: Path = REPO, leaves: frozenset[str] = frozenset({CLI})) -> set[Path]:
    """Every source file reached from the modules ``start`` by following ``dill_cli`` imports.

    ``leaves`` are included but not followed: cli.py's imports are per command
    (:func:`command_entry_modules`), not all of them."""
    todo = set().union(*(_with_parents(m) for m in start)) if start else set()
    seen: set[str] = set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        path = module_file(m, root)
        if path is None or m in leaves:
            continue
        for dep in _module_imports(path, m, root):
            todo.update(_with_parents(dep) - seen)
    return {module_file(m, root) for m in seen if module_file(m, root)}


def _commands(cli: ast.Module) -> dict[str, ast.FunctionDef]:
    """The typer commands of cli.py: command name -> function."""
    out = {}
    for f in cli.body:
        if not isinstance(f, ast.FunctionDef):
            continue
        for d in f.decorator_list:
            if isinstance(d, ast.Call) and ast.unparse(d.func) == "app.command":
                name = d.args[0].value if d.args else f.name.replace("_", "-")
                out[name] = f
    return out


def command_entry_modules(command: str, args: list[str], root: Path = REPO) -> set[str]:
    """The ``dill_cli`` modules that ``dill <command> <args>`` imports from cli.py."""
    cli_path = root / PACKAGE / "cli.py"
    cli = ast.parse(cli_path.read_text(), str(cli_path))
    commands = _commands(cli)
    if command not in commands:
        raise KeyError(f"dill {command}: no such command in {cli_path} (known: {', '.join(sorted(commands))})")
    helpers = {f.name: f for f in cli.body if isinstance(f, ast.FunctionDef)}
    module_level = [n for n in cli.body if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]
    found = {f"{PACKAGE}.cli"}
    for n in module_level:
        found |= imported_modules(n, f"{PACKAGE}.cli", False, root)
    todo, done = [commands[command]], set()
    while todo:
        f = todo.pop()
        if f.name in done:
            continue
        done.add(f.name)
        found |= imported_modules(f, f"{PACKAGE}.cli", False, root)
        for n in ast.walk(f):
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in helpers:
                if BRANCHES.get(n.func.id, lambda a: True)(args):
                    todo.append(helpers[n.func.id])
    return found


#: the README's presets (ablation rows, colour-view protocol): their stages are checked too, although the
#: default profile leaves them out of the DAG
PRESET_STUDY = {"variants": ["base", "base_sa", "entangled_la", "dill_wo_ch", "dill_wo_la", "dill"],
                "colour_view_variants": ["base", "dill", "dill_current"]}


def _params(root: Path) -> dict:
    params = yaml.safe_load((root / "params.yaml").read_text())
    for key, preset in PRESET_STUDY.items():  # the union keeps the default's own variants
        params["study"][key] = list(dict.fromkeys([*params["study"][key], *preset]))
    return params


def _lookup(variables: dict, dotted: str):
    cur = variables
    for key in dotted.split("."):
        cur = cur[key]
    return cur


def _interpolate(value, variables: dict):
    """DVC's ``${name}`` / ``${a.b}`` substitution for the strings of a stage."""
    if isinstance(value, str):
        return re.sub(r"\$\{\s*([\w.]+)\s*\}", lambda m: str(_lookup(variables, m.group(1))), value)
    if isinstance(value, list):
        return [_interpolate(v, variables) for v in value]
    if isinstance(value, dict):
        return {_interpolate(k, variables): _interpolate(v, variables) for k, v in value.items()}
    return value


def _items(items, params: dict) -> list:
    """A ``foreach`` list or a ``matrix`` axis: given inline, or ``${study.variants}`` (a list in params.yaml)."""
    if isinstance(items, str):
        return _lookup(params, re.fullmatch(r"\$\{\s*([\w.]+)\s*\}", items).group(1))
    return items


def dvc_stages(root: Path = REPO) -> dict[str, dict]:
    """The stages of dvc.yaml with ``foreach`` and ``matrix`` expanded: ``name@item`` (``name@a-b`` for a
    matrix, DVC's naming for scalar axes) -> ``{"cmd", "deps"}``."""
    doc = yaml.safe_load((root / "dvc.yaml").read_text())
    params = _params(root)
    stages = {}
    for name, spec in doc["stages"].items():
        if "foreach" in spec:
            for item in _items(spec["foreach"], params):
                body = _interpolate(spec["do"], {**params, "item": item})
                stages[f"{name}@{item}"] = body
        elif "matrix" in spec:
            axes = {key: _items(values, params) for key, values in spec["matrix"].items()}
            body = {k: v for k, v in spec.items() if k != "matrix"}
            for combo in itertools.product(*axes.values()):
                stages[f"{name}@{'-'.join(map(str, combo))}"] = _interpolate(body, {**params, "item": dict(zip(axes, combo))})
        else:
            stages[name] = _interpolate(spec, params)
    return {n: {"cmd": s["cmd"], "deps": [d if isinstance(d, str) else next(iter(d)) for d in s.get("deps", [])]}
            for n, s in stages.items()}


@functools.lru_cache(maxsize=None)
def stage_code(cmd: str, root: Path = REPO) -> frozenset[Path]:
    """The ``dill_cli`` source files that a stage's ``dill <command> ...`` runs."""
    argv = shlex.split(cmd)
    assert argv[0] == "dill", f"{cmd!r}: a stage runs something other than dill"
    return frozenset(import_closure(command_entry_modules(argv[1], argv[2:], root), root))


def missing_deps(deps: list[str], files: set[Path], root: Path = REPO) -> list[str]:
    """The files (relative to ``root``) that no dep covers: a dep covers itself and what is under it."""
    covered = [(root / d).resolve() for d in deps]
    out = []
    for f in sorted(files):
        f = f.resolve()
        if not any(f == c or c in f.parents for c in covered):
            out.append(str(f.relative_to(root.resolve())))
    return out


STAGES = dvc_stages()


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_stage_deps_cover_its_code(stage: str) -> None:
    s = STAGES[stage]
    missing = missing_deps(s["deps"], stage_code(s["cmd"]))
    assert not missing, f"dvc.yaml stage {stage} ({s['cmd']}) runs these files but does not list them in deps: {missing}"


def test_stage_deps_exist() -> None:
    """A dep on code that does not exist (a renamed module) covers nothing: DVC would fail on it."""
    for stage, s in STAGES.items():
        for d in s["deps"]:
            if d.startswith(PACKAGE):
                assert (REPO / d).exists(), f"dvc.yaml stage {stage}: dep {d} does not exist"


def _write(root: Path, rel: str, text: str = "") -> None:
    p = root / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)


def test_closure_follows_function_level_relative_and_string_imports(tmp_path: Path) -> None:
    """The analysis itself, on a toy package: what it must reach and what it must not."""
    _write(tmp_path, "dill_cli/__init__.py")
    _write(tmp_path, "dill_cli/errors.py")
    _write(tmp_path, "dill_cli/cli.py", (
        "from dill_cli.errors import DillError\n"
        "@app.command()\n"
        "def run(repr_: str = 'task'):\n"
        "    from dill_cli.a import f\n"
        "    _helper()\n"
        "    if repr_ == 'final':\n"
        "        _probe_final()\n"
        "def _helper():\n"
        "    import dill_cli.pkg.c\n"
        "def _probe_final():\n"
        "    from dill_cli import never\n"
        "@app.command('other')\n"
        "def other_cmd():\n"
        "    from dill_cli.never import x\n"))
    _write(tmp_path, "dill_cli/a.py", "def f():\n    from .b import g\n")
    _write(tmp_path, "dill_cli/b.py", "FAMILIES = {'x': 'dill_cli.pkg.d'}\n"
                                      "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import dill_cli.typed\n")
    _write(tmp_path, "dill_cli/pkg/__init__.py")
    _write(tmp_path, "dill_cli/pkg/c.py", "from . import e\n")
    _write(tmp_path, "dill_cli/pkg/d.py")
    _write(tmp_path, "dill_cli/pkg/e.py")
    _write(tmp_path, "dill_cli/never.py")
    _write(tmp_path, "dill_cli/typed.py")
    got = {str(p.relative_to(tmp_path)) for p in import_closure(command_entry_modules("run", [], tmp_path), tmp_path)}
    assert got == {"dill_cli/__init__.py", "dill_cli/cli.py", "dill_cli/errors.py", "dill_cli/a.py", "dill_cli/b.py",
                   "dill_cli/pkg/__init__.py", "dill_cli/pkg/c.py", "dill_cli/pkg/d.py", "dill_cli/pkg/e.py"}
    final = import_closure(command_entry_modules("run", ["--repr", "final"], tmp_path), tmp_path)
    assert tmp_path / "dill_cli/never.py" in final
    assert missing_deps(["dill_cli/pkg", "dill_cli/a.py"], {tmp_path / "dill_cli/pkg/c.py", tmp_path / "dill_cli/b.py"},
                        tmp_path) == ["dill_cli/b.py"]


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_stage_code_deps_are_code_it_runs(stage: str) -> None:
    """The other direction: a dep on dill_cli code the stage never reaches makes it re-run for nothing."""
    s = STAGES[stage]
    reached = {str(f.resolve().relative_to(REPO.resolve())) for f in stage_code(s["cmd"])}
    unused = [d for d in s["deps"] if d.startswith(PACKAGE)
              and not any(r == d.rstrip("/") or r.startswith(d.rstrip("/") + "/") for r in reached)]
    assert not unused, f"dvc.yaml stage {stage} ({s['cmd']}) lists code it does not run: {unused}"


#: the summary modules: the table a command prints at its end, beside its stage (``formats/summary.py``:
#: ``dill import`` and ``dill export``, which are no DVC stage)
SUMMARY_MODULES = sorted(str(p.relative_to(REPO)) for p in (REPO / PACKAGE).rglob("*summary.py"))


def _own_summary(cmd: str) -> set[str]:
    """The summary module(s) that the stage running ``cmd`` prints."""
    argv = shlex.split(cmd)
    command, args = argv[1], argv[2:]
    if command == "probe":
        repr_ = _option(args, "--repr") or "task"
        on = _option(args, "--on") or {"final": "scenes", "state": "suite"}.get(repr_, "pairs")
        name = {"suite": "suite", "scenes": "final"}.get(on, "similarity")
        return {f"{PACKAGE}/probe/{name}_summary.py"}
    return {"collect": {f"{PACKAGE}/data/collect_summary.py"}, "augment": {f"{PACKAGE}/data/augment_summary.py"},
            "pretrain-encoder": {f"{PACKAGE}/train/encoder_summary.py"},
            "pretrain-policy": {f"{PACKAGE}/train/policy_summary.py"},
            "finetune": {f"{PACKAGE}/train/policy_summary.py"},
            "evaluate": {f"{PACKAGE}/eval/evaluate_summary.py"}, "report": {f"{PACKAGE}/report/summary.py"}}[command]


def _covered(deps: list[str], rel: str) -> bool:
    return any(rel == d.rstrip("/") or rel.startswith(d.rstrip("/") + "/") for d in deps)


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_stage_deps_cover_only_its_own_summary(stage: str) -> None:
    """A stage runs its own command's summary module and no other's, and its deps cover no other's either
    (a package directory listed whole would): editing one stage's table re-runs that stage only."""
    s = STAGES[stage]
    own = _own_summary(s["cmd"])
    reached = {str(f.resolve().relative_to(REPO.resolve())) for f in stage_code(s["cmd"])}
    assert own <= set(SUMMARY_MODULES), f"{sorted(own - set(SUMMARY_MODULES))}: no such summary module"
    assert reached & set(SUMMARY_MODULES) == own, f"dvc.yaml stage {stage} ({s['cmd']}) runs the summary modules " \
                                                  f"{sorted(reached & set(SUMMARY_MODULES))}, expected {sorted(own)}"
    foreign = [m for m in SUMMARY_MODULES if m not in own and _covered(s["deps"], m)]
    assert not foreign, f"dvc.yaml stage {stage} ({s['cmd']}): its deps cover other stages' summary modules {foreign}"


def test_a_stage_summary_is_in_no_other_stage_closure() -> None:
    """The cases that issue 38 names: the evaluation stages do not depend on the policy trainers' summary, nor the
    collect stages on the evaluation's; and every summary module is some stage's (or import/export's)."""
    groups = {"evaluate": [], "collect": [], "finetune": [], "probe": []}
    for stage, s in STAGES.items():
        command = shlex.split(s["cmd"])[1]
        if command in groups:
            reached = {str(f.resolve().relative_to(REPO.resolve())) for f in stage_code(s["cmd"])}
            groups[command].append((stage, reached, s["deps"]))
    assert all(groups.values()), f"no dvc.yaml stage runs {[c for c, g in groups.items() if not g]}"
    not_in = {"evaluate": [f"{PACKAGE}/train/policy_summary.py", f"{PACKAGE}/train/encoder_summary.py"],
              "collect": [f"{PACKAGE}/eval/evaluate_summary.py", f"{PACKAGE}/data/augment_summary.py"],
              "finetune": [f"{PACKAGE}/train/encoder_summary.py", f"{PACKAGE}/eval/evaluate_summary.py"],
              "probe": [f"{PACKAGE}/eval/evaluate_summary.py", f"{PACKAGE}/train/policy_summary.py"]}
    for command, modules in not_in.items():
        for stage, reached, deps in groups[command]:
            for m in modules:
                assert m in SUMMARY_MODULES, f"{m}: no such summary module"
                assert m not in reached and not _covered(deps, m), f"dvc.yaml stage {stage} depends on {m}"
    owned = set().union(*(_own_summary(s["cmd"]) for s in STAGES.values()))
    assert set(SUMMARY_MODULES) - owned == {f"{PACKAGE}/formats/summary.py"}
