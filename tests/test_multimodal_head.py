"""The categorical (multimodal) action head: its loss, its decoding, and that it commits to a
mode where L1 regression lands between two demonstrated ones."""

from __future__ import annotations

import pytest
import torch
from conftest import SMOKE

from dill_cli.config import load_section
from dill_cli.errors import ConfigError
from dill_cli.models.heads import ActionHead
from dill_cli.models.policy import LossWeights, action_ce, build_policy, policy_loss


def test_categorical_head_shapes_decoding_and_loss():
    torch.manual_seed(0)
    head = ActionHead(16, chunk=3, hidden=32, num_blocks=1, action_dim=7, bins=11, value_range=1.0)
    cond = torch.randn(4, 16)
    logits = head.logits(cond)
    assert logits.shape == (4, 3, 7, 11)
    actions = head(cond)
    assert actions.shape == (4, 3, 7)
    torch.testing.assert_close(actions, head.bin_values[logits.argmax(-1)])
    assert set(torch.unique(actions).tolist()) <= set(torch.linspace(-1, 1, 11).tolist())
    # the loss is the cross-entropy of the value nearest each target, targets clipped to the range
    target = torch.full((4, 3, 7), 0.42)
    target[0, 0, 0] = 5.0  # clipped to the top value
    idx = torch.full((4, 3, 7), 7)  # round((0.42 + 1) / 0.2) = 7
    idx[0, 0, 0] = 10
    manual = torch.nn.functional.cross_entropy(logits.reshape(-1, 11), idx.reshape(-1), reduction="none")
    torch.testing.assert_close(action_ce(logits, head.bin_values, target), manual.view(4, 3, 7).sum(-1).mean())
    valid = torch.ones(4, 3, dtype=torch.bool)
    valid[:, 2] = False
    per = manual.view(4, 3, 7).sum(-1)[:, :2].mean()
    torch.testing.assert_close(action_ce(logits, head.bin_values, target, valid), per)
    with pytest.raises(ValueError):
        action_ce(logits, head.bin_values, target[:, :2])
    with pytest.raises(ValueError):
        ActionHead(16, 3, bins=1)
    with pytest.raises(ValueError):
        ActionHead(16, 3).logits(cond)


def _fit(head: ActionHead, cond: torch.Tensor, target: torch.Tensor, steps: int = 300) -> torch.Tensor:
    opt = torch.optim.Adam(head.parameters(), lr=3e-3)
    for _ in range(steps):
        out = {"actions": None, "action_logits": None, "action_values": head.bin_values}
        if head.bins:
            out["action_logits"] = head.logits(cond)
        else:
            out["actions"] = head(cond)
        loss = policy_loss(out, target, weights=LossWeights(l_act=1.0))["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return head(cond)


def test_the_categorical_head_commits_where_regression_averages():
    """One input, two demonstrated actions (-1 and +1, half each): L1 regression stays between
    them (any value in [-1, 1] is optimal and it starts near 0), the categorical head's mode is
    one of the two."""
    torch.manual_seed(0)
    cond = torch.randn(1, 8).expand(64, 8).contiguous()
    target = torch.ones(64, 1, 1)
    target[::2] = -1.0
    reg = _fit(ActionHead(8, 1, hidden=32, num_blocks=1, action_dim=1), cond, target)
    cat = _fit(ActionHead(8, 1, hidden=32, num_blocks=1, action_dim=1, bins=21, value_range=2.0), cond, target)
    assert reg.abs().max() < 0.5  # between the modes: no demonstration does this
    assert torch.allclose(cat.abs(), torch.ones_like(cat))  # exactly one demonstrated action
    assert len(torch.unique(cat)) == 1  # the same mode for the same input


def test_policy_with_a_categorical_head_trains_and_keeps_regression_checkpoints_unchanged():
    cfg = load_section("policy", SMOKE, ["policy.action_bins=16"])
    torch.manual_seed(0)
    model = build_policy(cfg, vocab_size=20)
    images = torch.randint(0, 255, (2, 3, 32, 32), dtype=torch.uint8)
    ids, mask = torch.randint(1, 20, (2, 5)), torch.ones(2, 5, dtype=torch.bool)
    proprio = torch.zeros(2, cfg.proprio_dim) if cfg.proprio_dim else None
    out = model(images, ids, mask, proprio)
    assert out["action_logits"].shape == (2, cfg.chunk, 7, 16)
    assert out["actions"].abs().max() <= cfg.action_range
    loss = policy_loss(out, torch.zeros(2, cfg.chunk, 7), weights=LossWeights(l_act=1.0))["loss"]
    loss.backward()
    assert model.action_head.out[1].weight.grad.abs().sum() > 0
    assert "action_head.bin_values" in model.state_dict()
    # a regression policy's parameters and outputs are what they were: no new state, no logits
    plain = build_policy(load_section("policy", SMOKE), vocab_size=20)
    assert not any("bin_values" in k for k in plain.state_dict())
    assert plain(images, ids, mask, proprio)["action_logits"] is None


@pytest.mark.parametrize("value", ["1", "-2"])
def test_bad_action_bins_is_one_config_error(value):
    with pytest.raises(ConfigError, match="policy.action_bins"):
        load_section("policy", SMOKE, [f"policy.action_bins={value}"])
