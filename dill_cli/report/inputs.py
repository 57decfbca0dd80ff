"""The metrics files the report reads, where the stages write them, and what to run when one is missing.

Layout under ``report.reports_dir`` (the stages' defaults):

| file | written by |
| --- | --- |
| ``collect/<split>.json`` | ``dill collect --split <split>`` (``SplitSummary.to_dict``) |
| ``augment/summary.json`` | ``dill augment`` |
| ``encoder/metrics.json``, ``encoder_entangled/metrics.json`` | ``dill pretrain-encoder [--objective entangled]`` |
| ``probe/{task,domain}.json`` | ``dill probe --repr task|domain`` |
| ``probe/final_<variant>.json`` | ``dill probe --repr final ... --run <variant>`` (DVC); ``final_<variant>_<split>.json`` (the default run name) is accepted too |
| ``policy/<variant>/{pretrain,confounded,original,colour_view}.json`` | ``dill pretrain-policy`` / ``dill finetune`` |
| ``eval/<variant>/{shortcut,robustness}.json`` | ``dill evaluate ... --run <variant>`` (DVC); ``eval/<variant>_<split>/`` (the default run name) is accepted too |
| ``eval/<variant>_colour_view/colour_view.json`` | ``dill evaluate --protocol colour_view ... --run <variant>_colour_view`` (DVC; also the default run name); ``eval/<variant>/colour_view.json`` is accepted too |
| ``policy_seeds/s<seed>/<variant>/confounded.json`` | ``dill finetune --split confounded`` with ``--set finetune.seed=<seed>`` (DVC stage ``finetune-confounded-seeds@<variant>-<seed>``) |
| ``eval_seeds/<variant>_s<seed>/shortcut.json`` | ``dill evaluate --protocol shortcut ... --run <variant>_s<seed>`` with ``--set evaluate.reports_dir=reports/eval_seeds`` (DVC stage ``evaluate-shortcut-seeds@<variant>-<seed>``) |
| ``policy/<variant>_pretrained/confounded.json``, ``eval/<variant>_pretrained/shortcut.json`` and their ``_seeds`` twins | the pipeline rows of ``study.pipeline_variants``: ``dill finetune ... --run <variant>_pretrained --set finetune.init=pretrain`` and its evaluation (DVC stages ``*-pipeline*``) |
| ``costs.json`` | ``python benchmarks/bench_policy_cost.py --json reports/costs.json`` |

A missing or unreadable file is not an error: the report shows "—" in its cells, names the
file and the command that writes it, and lists it among the warnings.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any, Iterator

from dill_cli.names import pipeline_base


def _stage(run: str, stage: str, pipeline_stage: str, seed: int | None = None) -> str:
    """The DVC stage that writes ``run``'s file: ``stage@<run>``, or for a pipeline row (``<variant>_pretrained``)
    ``pipeline_stage@<variant>``; ``-<seed>`` for a seed stage's matrix entry."""
    base = pipeline_base(run)
    name = f"{stage}@{run}" if base is None else f"{pipeline_stage}@{base}"
    return name if seed is None else f"{name}-{seed}"

#: protocol -> the split its policies are tuned on
PROTOCOL_SPLIT = {"shortcut": "confounded", "robustness": "original", "colour_view": "colour_view"}


def dig(d: Any, *keys: Any) -> Any:
    """``d[k1][k2]...``, or None where any level is missing (or not a mapping / list)."""
    for k in keys:
        if isinstance(d, dict):
            d = d.get(k)
        elif isinstance(d, list) and isinstance(k, int) and -len(d) <= k < len(d):
            d = d[k]
        else:
            return None
        if d is None:
            return None
    return d


def number(x: Any) -> float | None:
    """``x`` as a float when it is a (non-bool) number, else None."""
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


class Inputs:
    """Reads (and caches) the metrics files under ``root``; remembers what was missing and why."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self._cache: dict[Path, dict | None] = {}
        self.used: list[Path] = []  # files read successfully, in first-read order
        self.problems: dict[Path, str] = {}  # missing or unreadable file -> what to do
        self._trackers: list[list[str]] = []

    # --- low level ------------------------------------------------------------------------------
    def path(self, rel: str | Path) -> Path:
        return self.root / rel

    def _miss(self, path: Path, message: str) -> None:
        self.problems.setdefault(path, message)
        for t in self._trackers:
            if self.problems[path] not in t:
                t.append(self.problems[path])

    def read(self, rel: str | Path, hint: str) -> dict | None:
        """The JSON object in ``root/rel``, or None (recorded, with ``hint``: what to run)."""
        path = self.path(rel)
        if path not in self._cache:
            self._cache[path] = self._load(path, hint)
        if self._cache[path] is None:
            self._miss(path, self.problems.get(path) or f"`{path}` is missing: {hint}")
        return self._cache[path]

    def _load(self, path: Path, hint: str) -> dict | None:
        if not path.is_file():
            self.problems[path] = f"`{path}` is missing: {hint}"
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            self.problems[path] = f"`{path}` is unreadable ({type(e).__name__}): {hint}"
            return None
        if not isinstance(data, dict):
            self.problems[path] = f"`{path}` does not hold a JSON object: {hint}"
            return None
        self.used.append(path)
        return data

    def first(self, rels: list[str], hint: str) -> dict | None:
        """The first of ``rels`` that exists (the first one is the one reported when none does)."""
        for rel in rels[1:]:
            if self.path(rel).is_file() and not self.path(rels[0]).is_file():
                return self.read(rel, hint)
        return self.read(rels[0], hint)

    @contextlib.contextmanager
    def track(self) -> Iterator[list[str]]:
        """Collect the problem messages of the files missed inside the block (for a table's notes)."""
        notes: list[str] = []
        self._trackers.append(notes)
        try:
            yield notes
        finally:
            self._trackers.remove(notes)

    @property
    def warnings(self) -> list[str]:
        return list(self.problems.values())

    # --- the stages' files ----------------------------------------------------------------------
    def collect(self, split: str) -> dict | None:
        return self.read(f"collect/{split}.json", f"run `dill collect --split {split}` (DVC stage collect@{split})")

    def augment(self) -> dict | None:
        return self.read("augment/summary.json", "run `dill augment` (DVC stage augment)")

    def encoder(self, objective: str = "tdd") -> dict | None:
        if objective == "tdd":
            return self.read("encoder/metrics.json", "run `dill pretrain-encoder` (DVC stage pretrain-encoder)")
        return self.read("encoder_entangled/metrics.json",
                         "run `dill pretrain-encoder --objective entangled` (DVC stage pretrain-entangled)")

    def probe(self, branch: str) -> dict | None:
        return self.read(f"probe/{branch}.json", f"run `dill probe --repr {branch}` (DVC stage probe-encoder@{branch})")

    def final_probe(self, variant: str, split: str) -> dict | None:
        return self.first([f"probe/final_{variant}.json", f"probe/final_{variant}_{split}.json"],
                          f"run `dill probe --repr final --policy data/policy/{variant}/{split}/policy.pt --run "
                          f"{variant}` (DVC stage probe-final@{variant})")

    def final_probe_runs(self) -> list[str]:
        """Run names of every ``probe/final_<run>.json`` present."""
        d = self.path("probe")
        return sorted(p.stem[len("final_"):] for p in d.glob("final_*.json")) if d.is_dir() else []

    def suite_probe(self, run: str, how: str) -> dict | None:
        """``probe/suite_<run>.json``: ``dill probe --on suite`` of an encoder or a policy (``how``: the stage)."""
        return self.read(f"probe/suite_{run}.json", how)

    def suite_probe_runs(self) -> list[str]:
        """Run names of every ``probe/suite_<run>.json`` present."""
        d = self.path("probe")
        return sorted(p.stem[len("suite_"):] for p in d.glob("suite_*.json")) if d.is_dir() else []

    def policy(self, variant: str, name: str) -> dict | None:
        base = pipeline_base(variant)
        if name == "pretrain":
            hint = f"run `dill pretrain-policy --variant {variant}` (DVC stage pretrain-policy@{variant})"
        elif base is not None:
            hint = (f"run `dill finetune --variant {base} --split {name} --run {variant} --set finetune.init=pretrain` "
                    f"(DVC stage {_stage(variant, '', 'finetune-pipeline')})")
        else:
            hint = (f"run `dill finetune --variant {variant} --split {name}` "
                    f"(DVC stage finetune-{name.replace('_', '-')}@{variant})")
        return self.read(f"policy/{variant}/{name}.json", hint)

    def evaluation(self, variant: str, protocol: str) -> dict | None:
        split = PROTOCOL_SPLIT[protocol]
        if protocol == "colour_view":  # DVC's run name is the default one, <variant>_colour_view
            return self.first([f"eval/{variant}_{split}/{protocol}.json", f"eval/{variant}/{protocol}.json"],
                              f"run `dill evaluate --protocol {protocol} --policy data/policy/{variant}/{split}/"
                              f"policy.pt --run {variant}_{split}` (DVC stage evaluate-colour-view@{variant})")
        stage = _stage(variant, f"evaluate-{protocol}", "evaluate-pipeline")
        return self.first([f"eval/{variant}/{protocol}.json", f"eval/{variant}_{split}/{protocol}.json"],
                          f"run `dill evaluate --protocol {protocol} --policy data/policy/{variant}/{split}/policy.pt "
                          f"--run {variant}` (DVC stage {stage})")

    # --- the runs over training seeds (study.seeds x study.seed_variants) -------------------------
    def seeded_policy(self, variant: str, seed: int) -> dict | None:
        """``policy_seeds/s<seed>/<variant>/confounded.json``: the confounded tuning of one training seed."""
        base = pipeline_base(variant)
        how = (f"--variant {base} --run {variant} --set finetune.init=pretrain" if base is not None
               else f"--variant {variant}")
        stage = _stage(variant, "finetune-confounded-seeds", "finetune-pipeline-seeds", seed)
        return self.read(f"policy_seeds/s{seed}/{variant}/confounded.json",
                         f"run `dill finetune --split confounded {how} --set finetune.seed={seed} --set "
                         f"finetune.out_dir=data/policy_seeds/s{seed} --set finetune.reports_dir=reports/policy_seeds/"
                         f"s{seed} --set finetune.start_dir=data/policy` (DVC stage {stage})")

    def seeded_evaluation(self, variant: str, seed: int) -> dict | None:
        """``eval_seeds/<variant>_s<seed>/shortcut.json``: the shortcut protocol of one training seed."""
        stage = _stage(variant, "evaluate-shortcut-seeds", "evaluate-pipeline-seeds", seed)
        return self.read(f"eval_seeds/{variant}_s{seed}/shortcut.json",
                         f"run `dill evaluate --protocol shortcut --policy data/policy_seeds/s{seed}/{variant}/"
                         f"confounded/policy.pt --run {variant}_s{seed} --set evaluate.reports_dir=reports/eval_seeds` "
                         f"(DVC stage {stage})")

    def costs(self) -> dict | None:
        return self.read("costs.json", "run `python benchmarks/bench_policy_cost.py --json "
                                       f"{self.path('costs.json')}` (peak memory and inference latency)")
