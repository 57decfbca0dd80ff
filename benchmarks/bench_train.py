"""Policy training samples/s: this tree against a base commit (default: main before the change), in one run.

    python benchmarks/bench_train.py [--data data] [--variant dill] [--steps 150] [--repeats 2]
                                     [--nproc 1] [--base REF] [--set key=value ...] [--no-profile]

Two parts, one run:

**Where a step's time goes** (this tree, in this process, ``finetune.threads`` threads): one
finetuning step of ``--variant`` on ``--data``'s confounded split, split into batch building,
forward (per top-level module, by forward hooks), loss, backward and the optimiser update; the
step's floating-point operations (``torch.utils.flop_counter``: matmuls, convolutions and
attention, forward and backward); and the rates this machine reaches on a square matmul and on
the model's largest convolution with the same thread count. The achieved rate (FLOPs / compute
time) against those is how far the step is from what the kernels can do.

**Old against new.** ``dill finetune`` of ``--variant`` for ``--steps`` steps from scratch,
each run in a fresh process, interleaved (old, new, new, old, ...; the machine's load drifts):

* *old*: the code of ``--base`` (``git archive``), one process with ``finetune.threads`` threads:
  how main trained before this change;
* *new*: this tree, one process like *old* (what ``dill finetune`` runs); with ``--nproc`` > 1
  under ``torchrun --nproc-per-node=--nproc`` with one thread per process (data-parallel, gloo;
  the global batch and the losses are the same).

Both sides read the same ``--params`` file (an old tree's own ``params.yaml`` may describe
another model).

Both start with the same cached encoder targets (copied in; their computation is not timed).
It prints samples/s of both (global batch x steps / the loop's wall time, medians over
``--repeats``), the new/old ratio and how far apart the loss curves are (the largest
difference of the 20-step moving average of the total loss, relative to the old curve's).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASE_REF = "c850c5b"  # main when last measured (1.00x: the change tried then was reverted); the first change's base was bae248a


def _finetune_cmd(tree: Path, nproc: int, out: Path, variant: str, data: str, steps: int, sets: list[str],
                  threads: int, params: str) -> tuple[list[str], dict]:
    # both sides read the same params file: an old tree's own params.yaml may describe another model
    args = ["finetune", "--variant", variant, "--split", "confounded", "--params", params,
            "--set", f"finetune.data_dir={data}", "--set", f"finetune.out_dir={out}/policy",
            "--set", f"finetune.reports_dir={out}/reports", "--set", f"finetune.steps={steps}",
            "--set", "finetune.init=scratch", "--set", f"finetune.threads={threads}",
            "--set", f"finetune.checkpoint_every={steps}"]
    for s in sets:
        args += ["--set", s]
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": str(threads)}
    if nproc > 1:
        torchrun = Path(sys.executable).with_name("torchrun")
        return [str(torchrun), "--standalone", f"--nproc-per-node={nproc}", "-m", "dill_cli.cli", *args], env
    return [sys.executable, "-m", "dill_cli.cli", *args], env


def _run(tree: Path, nproc: int, variant: str, data: str, steps: int, sets: list[str], threads: int,
         cache: Path | None, work: Path, params: str) -> dict:
    """One finetuning run in fresh processes: its loop time and loss history."""
    out = Path(tempfile.mkdtemp(dir=work))
    if cache is not None:
        shutil.copytree(cache, out / "policy" / "cache")
    cmd, env = _finetune_cmd(tree, nproc, out, variant, data, steps, sets, threads, params)
    # cwd = the tree: `python -m` puts the working directory first on sys.path
    done = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(cmd[:3])} failed:\n{done.stderr[-2000:]}")
    metrics = json.loads((out / "reports" / variant / "confounded.json").read_text())
    import torch

    history = torch.load(out / "policy" / variant / "confounded" / "last.pt", map_location="cpu",
                         weights_only=False)["history"]
    shutil.rmtree(out / "policy" / variant, ignore_errors=True)
    return {"train_s": metrics["train_seconds"], "data_share": metrics["data_share"],
            "loss": [float(r["loss"]) for r in history], "dir": out}


def _moving(xs: list[float], k: int = 20) -> list[float]:
    return [statistics.fmean(xs[max(0, i - k + 1): i + 1]) for i in range(len(xs))]


def _profile(data: str, variant: str, sets: list[str], params: str, reps: int = 12) -> None:
    """Where one step's time goes, its FLOPs and the machine's matmul / conv rates."""
    sys.path.insert(0, str(REPO))
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from dill_cli.config import load_section
    from dill_cli.train.distributed import Dist
    from dill_cli.train.loop import step_generator
    from dill_cli.train.policy import setup
    from dill_cli.train.variants import get_variant

    work = tempfile.mkdtemp(prefix="bench_train_prof_")
    cfg = load_section("finetune", params, [f"finetune.data_dir={data}", f"finetune.out_dir={work}",
                                            "finetune.init=scratch", *sets])
    mc = load_section("policy", params, sets)
    torch.set_num_threads(cfg.threads)
    run = setup(cfg, mc, get_variant(variant), "confounded", Dist())  # what the trainer steps through
    model, step = run.model, run.step
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=cfg.lr, fused=True)

    def loss(out: dict, b: dict, i: int) -> torch.Tensor:
        return step.losses(out, b, step_generator(cfg.seed, i))["loss"]

    parts = {"backbone.cnn": model.backbone.cnn, "backbone.encoder (transformer)": model.backbone.encoder,
             "lookahead head": model.lookahead, "current head": model.current, "action head": model.action_head}
    for name in ("kp_stem", "kp_conv"):
        if getattr(model.backbone, name, None) is not None:
            parts[f"backbone.{name} (keypoints)"] = getattr(model.backbone, name)
    fwd_ms = {k: 0.0 for k in parts}
    for name, mod in parts.items():
        if mod is None:
            continue
        mod.register_forward_pre_hook(lambda m, a: setattr(m, "_t0", time.perf_counter()))
        mod.register_forward_hook(lambda m, a, o, name=name: fwd_ms.__setitem__(
            name, fwd_ms[name] + 1000 * (time.perf_counter() - m._t0)))
    t = {"batch": 0.0, "forward": 0.0, "loss": 0.0, "backward": 0.0, "update": 0.0}
    for i in range(reps + 2):
        if i == 2:
            t, fwd_ms = {k: 0.0 for k in t}, {k: 0.0 for k in parts}
        t0 = time.perf_counter()
        b = step.batch(i)
        t1 = time.perf_counter()
        out = step.net(b)
        t2 = time.perf_counter()
        total = loss(out, b, i)
        t3 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        total.backward()
        t4 = time.perf_counter()
        opt.step()
        t5 = time.perf_counter()
        for k, dt in zip(t, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
            t[k] += 1000 * dt
    t = {k: v / reps for k, v in t.items()}
    by_module = {k: v / reps for k, v in fwd_ms.items()}  # before the passes below fire the hooks again
    counter = FlopCounterMode(display=False)
    b = step.batch(0)
    with counter:
        loss(step.net(b), b, 0).backward()
    gflop = counter.get_total_flops() / 1e9

    def rate(fn, flop: float, n: int = 10) -> float:
        with torch.no_grad():
            for _ in range(2):
                fn()
            s = time.perf_counter()
            for _ in range(n):
                fn()
        return flop * n / (time.perf_counter() - s) / 1e9

    a, c = torch.randn(512, 512), torch.randn(512, 512)
    mm_rate = rate(lambda: a @ c, 2 * 512 ** 3)
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    shapes: dict = {}
    for m in convs:
        m.register_forward_hook(lambda m, a, o: shapes.__setitem__(m, (a[0].shape, o.shape)))
    with torch.no_grad():
        step.net(b)
    big = max(shapes, key=lambda m: shapes[m][1].numel() * m.in_channels * m.kernel_size[0] * m.kernel_size[1])
    x = torch.randn(shapes[big][0])
    conv_flop = 2 * shapes[big][1].numel() * big.in_channels * big.kernel_size[0] * big.kernel_size[1] / big.groups
    conv_rate = rate(lambda: big(x), conv_flop)
    compute = t["forward"] + t["loss"] + t["backward"]
    print(f"\n== one step of {variant} (batch {cfg.batch}, {cfg.threads} thread(s), "
          f"{sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters), ms ==")
    for k, v in t.items():
        print(f"  {k:<10} {v:7.1f}")
    print(f"  {'total':<10} {sum(t.values()):7.1f}")
    print("  forward by module:")
    for k, v in by_module.items():
        print(f"    {k:<34} {v:6.1f}")
    print(f"  FLOPs per step (forward + backward): {gflop:.2f} GFLOP -> achieved {gflop / compute * 1e3:.1f} GFLOP/s "
          f"over forward + loss + backward")
    print(f"  this machine, {cfg.threads} thread(s): matmul 512^3 {mm_rate:.1f} GFLOP/s; the largest conv "
          f"({big.in_channels}->{big.out_channels} k{big.kernel_size[0]} on {tuple(shapes[big][0][2:])}) "
          f"{conv_rate:.1f} GFLOP/s forward")
    print(f"  the step reaches {gflop / compute * 1e3 / mm_rate:.0%} of the matmul rate")
    shutil.rmtree(work, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--variant", default="dill")
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=2, help="runs of each side, interleaved (medians)")
    ap.add_argument("--nproc", type=int, default=1, help="processes of the new side (1: one process)")
    ap.add_argument("--base", default=BASE_REF, help="the old side's commit")
    ap.add_argument("--set", action="append", default=[], dest="sets", metavar="KEY=VALUE")
    ap.add_argument("--no-profile", action="store_true")
    a = ap.parse_args()
    data = str(Path(a.data).resolve())
    if not (Path(data) / "confounded.h5").exists():
        raise SystemExit(f"{data}/confounded.h5: no dataset (run `dill collect --split confounded` first)")
    sys.path.insert(0, str(REPO))
    from dill_cli.config import load_section

    cfg = load_section("finetune", a.params, [f"finetune.data_dir={data}", *a.sets])
    encoder = Path(cfg.encoder)
    if not encoder.exists() and (Path(data) / "encoder" / "encoder.pt").exists():  # the data's own, as `dvc repro` leaves it
        encoder = Path(data) / "encoder" / "encoder.pt"
    sets = [*a.sets, f"finetune.encoder={encoder.resolve()}"]
    if not a.no_profile:
        _profile(data, a.variant, sets, a.params)

    work = Path(tempfile.mkdtemp(prefix="bench_train_"))
    old_tree = work / "old"
    old_tree.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", a.base], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(old_tree)], input=archive, check=True)
    print(f"\nold: {a.base} in one process, {cfg.threads} thread(s); new: this tree, "
          + (f"{a.nproc} processes x 1 thread (torchrun, gloo)" if a.nproc > 1 else f"one process, {cfg.threads} thread(s)"))
    # the first (untimed) run computes the encoder targets; every timed run gets a copy
    params = str(Path(a.params).resolve())
    first = _run(REPO, 1, a.variant, data, 1, sets, cfg.threads, None, work, params)
    cache = first["dir"] / "policy" / "cache"
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    order = ["old", "new", "new", "old"] * ((a.repeats + 1) // 2)
    for side in order[: 2 * a.repeats]:
        tree, nproc, threads = (old_tree, 1, cfg.threads) if side == "old" else \
            (REPO, a.nproc, 1 if a.nproc > 1 else cfg.threads)
        r = _run(tree, nproc, a.variant, data, a.steps, sets, threads, cache if cache.exists() else None, work,
                 params)
        runs[side].append(r)
        print(f"  {side}: {cfg.batch * a.steps / r['train_s']:7.1f} samples/s  (loop {r['train_s']:.1f} s, "
              f"batch building {r['data_share']:.0%} of it)", flush=True)
    sps = {k: statistics.median(cfg.batch * a.steps / r["train_s"] for r in v) for k, v in runs.items()}
    old_curve, new_curve = _moving(runs["old"][0]["loss"]), _moving(runs["new"][0]["loss"])
    gap = max(abs(o - n) / abs(o) for o, n in zip(old_curve, new_curve))
    print(f"\nsamples/s  old {sps['old']:.1f}  new {sps['new']:.1f}  ratio new/old {sps['new'] / sps['old']:.2f}x "
          f"(goal >= 2x)")
    print(f"loss curves: 20-step moving averages differ by at most {gap:.2%} of the old one's "
          f"(first {old_curve[0]:.3f} / {new_curve[0]:.3f}, last {old_curve[-1]:.3f} / {new_curve[-1]:.3f})")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
