"""Run by tests/test_distributed.py under torchrun (gloo, CPU): one process per rank.

    python -m torch.distributed.run --nproc-per-node=2 tests/ddp_worker.py DATA OUT

Every rank logs the files it renames into place (``os.replace``: every output of dill is
written to a temporary file and renamed, :mod:`dill_cli.atomic`) and writes what it saw to
``OUT/rank<r>.json``: the gradients of the toy loss, the training histories and metrics.
The single-process references are computed by the test itself, with the same functions.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
from torch import nn  # noqa: E402

SMOKE = Path(__file__).resolve().parents[1] / "configs" / "smoke.yaml"
TOY_BATCH = 8


# --- shared with the test (the single-process references) ------------------------------------------

def toy_problem() -> tuple[nn.Module, torch.Tensor, torch.Tensor, torch.Tensor]:
    """A linear 'policy' and a global batch: inputs, action targets, latent targets."""
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    return (nn.Linear(6, 10), torch.randn(TOY_BATCH, 6, generator=g), torch.randn(TOY_BATCH, 3, generator=g),
            torch.randn(TOY_BATCH, 4, generator=g))


def toy_loss(model: nn.Module, x: torch.Tensor, a: torch.Tensor, zt: torch.Tensor, gather=lambda t: t) -> dict:
    """L1 on the local rows + InfoNCE and SIGReg on gathered rows: L_policy's structure."""
    from dill_cli.losses import info_nce, sigreg

    out = model(x)
    act = (out[:, :3] - a).abs().sum(1).mean()
    look = info_nce(gather(out[:, 3:7]), gather(zt), 0.1)
    dis = sigreg(gather(out[:, 4:10]), num_directions=8, generator=torch.Generator().manual_seed(1))
    return {"loss": act + 0.5 * look + 0.5 * dis, "act": act, "look": look, "dis": dis}


def configs(data: Path, out: Path) -> dict:
    """The smoke configs of every stage the worker runs, in ``out``."""
    from dill_cli.config import load_section

    e = [f"pretrain_encoder.data_dir={data}", f"pretrain_encoder.out_dir={out / 'encoder'}",
         f"pretrain_encoder.reports_dir={out / 'reports_encoder'}", "pretrain_encoder.steps=4",
         "pretrain_encoder.checkpoint_every=2", "pretrain_encoder.threads=1"]
    p = [f"{sec}.{k}={v}" for sec in ("pretrain_policy", "finetune")
         for k, v in (("data_dir", data), ("encoder", data / "encoder" / "encoder.pt"),
                      ("entangled_encoder", data / "encoder_entangled" / "encoder.pt"), ("out_dir", out / "policy"),
                      ("reports_dir", out / "reports_policy"), ("threads", 1))]
    return {"encoder": load_section("pretrain_encoder", SMOKE, e),
            "pretrain": load_section("pretrain_policy", SMOKE, p + ["pretrain_policy.steps=3"]),
            "finetune": load_section("finetune", SMOKE, p + ["finetune.steps=2"]),
            "policy": load_section("policy", SMOKE, p)}


# --- the worker ------------------------------------------------------------------------------------

def main(data: Path, out: Path) -> None:
    writes: list[str] = []
    real_replace = os.replace

    def logged_replace(src, dst, *args, **kwargs):
        writes.append(str(dst))
        return real_replace(src, dst, *args, **kwargs)

    os.replace = logged_replace
    from dill_cli.train.distributed import distributed
    from dill_cli.train.encoder import run_pretrain_encoder
    from dill_cli.train.policy import run_finetune, run_pretrain_policy

    report: dict = {}
    with distributed("cpu") as dist:  # the process group, reused by every run below
        report["rank"], report["world_size"] = dist.rank, dist.world_size

        # gradients of a toy loss with the gathered terms, through DDP
        model, x, a, zt = toy_problem()
        net = dist.wrap(model)
        sl = slice(dist.rank * TOY_BATCH // dist.world_size, (dist.rank + 1) * TOY_BATCH // dist.world_size)
        losses = toy_loss(net, x[sl], a[sl], zt[sl], dist.gather)
        losses["loss"].backward()
        report["toy"] = {"losses": dist.mean(losses),
                         "grads": {n: p.grad.tolist() for n, p in model.named_parameters()}}

        cfgs = configs(data, out)
        # the Task-Domain Encoder, then a resume from its step-2 checkpoint
        last = Path(cfgs["encoder"].out_dir) / "last.pt"
        saved = out / "last_step2.pt"

        def keep_step2(step: int, row: dict) -> None:  # rank 0 only; last.pt holds step 2 here
            if step == 2:
                shutil.copyfile(last, saved)

        report["encoder"] = run_pretrain_encoder(cfgs["encoder"], on_step=keep_step2, device="cpu")
        report["encoder_history"] = json.loads((Path(cfgs["encoder"].reports_dir) / "history.json").read_text()) \
            if dist.is_main else None
        if dist.is_main:
            shutil.copyfile(Path(cfgs["encoder"].out_dir) / "encoder.pt", out / "encoder_full.pt")
            shutil.copyfile(saved, last)
        dist.barrier()
        report["encoder_resumed"] = run_pretrain_encoder(cfgs["encoder"], resume=True, device="cpu")
        report["encoder_resumed_history"] = json.loads(
            (Path(cfgs["encoder"].reports_dir) / "history.json").read_text()) if dist.is_main else None

        # the policy: pretraining (targets computed and cached by rank 0), then finetuning
        for stage in ("pretrain", "finetune"):
            if stage == "pretrain":
                m = run_pretrain_policy(cfgs["pretrain"], cfgs["policy"], "dill", device="cpu")
            else:
                m = run_finetune(cfgs["finetune"], cfgs["policy"], "dill", "confounded", device="cpu")
            report[stage] = m
            if dist.is_main:
                sub = "pretrain" if stage == "pretrain" else "confounded"
                ck = torch.load(out / "policy" / "dill" / sub / "last.pt", weights_only=False)
                report[f"{stage}_history"] = ck["history"]
        report["writes"] = writes
        Path(out / f"rank{dist.rank}.json").write_text(json.dumps(report))
        dist.barrier()


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
