"""The shared training loop (``dill_cli.train.loop``) on a toy regression, no simulator: the
plain AdamW step when its options are off, gradient clipping and weight EMA when on, resume
after a kill, and the run identity that resume checks."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch
from conftest import SMOKE
from torch import nn

from dill_cli.config import load_section, to_dict
from dill_cli.errors import ConfigError, DataError
from dill_cli.train.distributed import Dist
from dill_cli.train.loop import Step, recorded_config, train, warmup_cosine


@dataclass
class _Cfg:
    seed: int = 0
    steps: int = 6
    lr: float = 0.05
    weight_decay: float = 0.01
    warmup_steps: int = 2
    grad_clip: float = 0.0
    ema: float = 0.0
    checkpoint_every: int = 2


class _Net(nn.Module):
    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, b: dict) -> dict:
        return {"y": self.model(b["x"])}


def _batch(i: int) -> dict:
    x = torch.randn(8, 3, generator=torch.Generator().manual_seed(i))
    return {"x": x, "y": x @ torch.tensor([[1.0], [-2.0], [0.5]]) * 10}


def _losses(out: dict, b: dict, gen: torch.Generator) -> dict[str, torch.Tensor]:
    return {"loss": ((out["y"] - b["y"]) ** 2).mean()}


def _train(cfg: _Cfg, last: Path, resume: bool = False, on_step=None, identity: dict | None = None):
    torch.manual_seed(0)
    model = nn.Linear(3, 1)
    run = train(cfg, Dist(), model, Step(_batch, _Net(model), _losses), last,
                identity or {"config": recorded_config(cfg)}, resume, on_step)
    return model, run


def _by_hand(cfg: _Cfg) -> tuple[list[float], list[torch.Tensor]]:
    """The same run written out: AdamW, the warm-up/cosine schedule, clipping, EMA."""
    torch.manual_seed(0)
    model = nn.Linear(3, 1)
    params = list(model.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: warmup_cosine(s, cfg.steps, cfg.warmup_steps))
    avg = [p.detach().clone() for p in params]
    losses = []
    for i in range(cfg.steps):
        b = _batch(i)
        loss = ((model(b["x"]) - b["y"]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        sched.step()
        with torch.no_grad():
            for a, p in zip(avg, params):
                a.mul_(cfg.ema).add_(p, alpha=1 - cfg.ema)
        losses.append(float(loss.detach()))
    return losses, [a.detach() for a in (avg if cfg.ema else params)]


@pytest.mark.parametrize("options", [{}, {"grad_clip": 0.5}, {"ema": 0.9}, {"grad_clip": 0.5, "ema": 0.9}])
def test_loop_is_the_plain_step_with_its_options(options, tmp_path):
    cfg = _Cfg(**options)
    model, run = _train(cfg, tmp_path / "last.pt")
    losses, weights = _by_hand(cfg)
    assert [r["loss"] for r in run.history] == pytest.approx(losses, rel=1e-6)
    for p, w in zip(model.parameters(), weights):
        torch.testing.assert_close(p.detach(), w)
    if not options:  # off: the very same floats as a hand-written AdamW loop
        assert [r["loss"] for r in run.history] == losses
        assert all(torch.equal(p, w) for p, w in zip(model.parameters(), weights))
    assert run.start == 0 and run.done == cfg.steps and set(run.final) == {"loss"}


def test_options_change_the_result(tmp_path):
    plain, _ = _train(_Cfg(), tmp_path / "a.pt")
    for options in ({"grad_clip": 0.5}, {"ema": 0.9}):
        other, _ = _train(_Cfg(**options), tmp_path / f"{sorted(options)[0]}.pt")
        assert not torch.equal(plain.weight, other.weight), options


@pytest.mark.parametrize("options", [{}, {"grad_clip": 0.5, "ema": 0.9}])
def test_resume_after_a_kill_continues_exactly(options, tmp_path):
    cfg = _Cfg(**options)
    full, full_run = _train(cfg, tmp_path / "full.pt")

    class Killed(Exception):
        pass

    def die(i: int, row: dict) -> None:
        if i == 3:  # after the step-2 checkpoint, before the step-4 one
            raise Killed

    with pytest.raises(Killed):
        _train(cfg, tmp_path / "cut.pt", on_step=die)
    assert torch.load(tmp_path / "cut.pt", weights_only=False)["step"] == 2
    resumed, run = _train(cfg, tmp_path / "cut.pt", resume=True)
    assert run.start == 2 and run.history == full_run.history
    assert all(torch.equal(a, b) for a, b in zip(full.parameters(), resumed.parameters()))


def test_resume_checks_the_run_identity(tmp_path):
    cfg = _Cfg(steps=2)
    _train(cfg, tmp_path / "last.pt", identity={"config": recorded_config(cfg), "objective": "tdd"})
    with pytest.raises(DataError, match="other parameters"):
        _train(dataclasses.replace(cfg, lr=0.5), tmp_path / "last.pt", resume=True)
    # a checkpoint without a key resumes when ``legacy`` gives that key's old value
    ck = torch.load(tmp_path / "last.pt", weights_only=False)
    del ck["objective"]
    torch.save(ck, tmp_path / "old.pt")
    torch.manual_seed(0)
    model = nn.Linear(3, 1)
    run = train(cfg, Dist(), model, Step(_batch, _Net(model), _losses), tmp_path / "old.pt",
                {"config": recorded_config(cfg), "objective": "tdd"}, True, legacy={"objective": "tdd"})
    assert run.start == 2


#: the keys of pretrain_encoder.model that it gained when it became the encoder's own config
_ENCODER_KEYS_ADDED_LATER = ("vjepa_config", "lora_dropout", "lora_targets")


def test_encoder_keys_added_later_are_recorded_only_when_set():
    """pretrain_encoder.model is the encoder's config (dill_cli.config.EncoderConfig): the keys it gained
    then are left out of the recorded config at their defaults, so that the runs recorded before resume."""
    cfg = load_section("pretrain_encoder", SMOKE)
    assert list(recorded_config(cfg)["model"]) == ["backbone", "d_z", "num_queries", "num_heads", "channels", "tubelet",
                                                   "vjepa_model", "local_files_only", "lora_rank", "lora_alpha"]
    assert set(_ENCODER_KEYS_ADDED_LATER) <= set(to_dict(cfg)["model"])
    on = load_section("pretrain_encoder", SMOKE, ["pretrain_encoder.model.lora_dropout=0.1",
                                                  "pretrain_encoder.model.lora_targets=[query, value]"])
    assert on.model.lora_targets == ("query", "value")
    model = recorded_config(on)["model"]
    assert model["lora_dropout"] == 0.1 and model["lora_targets"] == ("query", "value") and "vjepa_config" not in model


def test_loop_options_are_validated_and_recorded_only_when_on():
    for section in ("pretrain_encoder", "pretrain_policy", "finetune"):
        cfg = load_section(section, SMOKE)
        assert cfg.grad_clip == 0.0 and cfg.ema == 0.0
        # off: the recorded config is the one runs recorded before the options existed
        expected = {k: v for k, v in to_dict(cfg).items() if k not in ("grad_clip", "ema")}
        if section == "pretrain_encoder":  # and the encoder keys that the section gained later, at their defaults
            expected["model"] = {k: v for k, v in expected["model"].items() if k not in _ENCODER_KEYS_ADDED_LATER}
        expected.pop("dis_estimator")  # L_dis's estimator: a key every section gained later
        if section == "pretrain_encoder":  # L_task's positives, L_view's and L_action's weights: keys gained later
            expected.pop("task_positives")
            expected.pop("l_view")
            expected.pop("l_action")
            expected.pop("artifact_dir")
            expected.pop("frozen")
        if section == "finetune":  # per_split and start_dir: keys the section gained later, at their defaults
            expected.pop("per_split")
            expected.pop("start_dir")
        assert recorded_config(cfg) == expected
        on = load_section(section, SMOKE, [f"{section}.grad_clip=1.0", f"{section}.ema=0.99"])
        assert recorded_config(on)["grad_clip"] == 1.0 and recorded_config(on)["ema"] == 0.99
        for bad in ("grad_clip=-1", "ema=1.0", "ema=-0.1"):
            with pytest.raises(ConfigError, match=f"{section}.{bad.split('=')[0]}"):
                load_section(section, SMOKE, [f"{section}.{bad}"])


def test_a_failing_batch_stops_the_run_with_its_own_error(tmp_path):
    """Batches are built one step ahead in a thread: an error there still reaches the caller
    as itself, at the step that needs the batch, after the checkpoints before it."""
    calls = []

    def batch(i: int) -> dict:
        calls.append(i)
        if i == 3:
            raise DataError("frame 3 is unreadable")
        return _batch(i)

    torch.manual_seed(0)
    model = nn.Linear(3, 1)
    done = []
    with pytest.raises(DataError, match="frame 3 is unreadable"):
        train(_Cfg(), Dist(), model, Step(batch, _Net(model), _losses), tmp_path / "last.pt",
              {"config": recorded_config(_Cfg())}, False, lambda i, row: done.append(i))
    assert done == [0, 1, 2] and calls == [0, 1, 2, 3]
    assert torch.load(tmp_path / "last.pt", weights_only=False)["step"] == 2
