"""Pooling head, conv video backbone, task/domain encoders, tiny V-JEPA 2 + LoRA."""

from __future__ import annotations

import math
import sys

import pytest
import torch

from dill_cli.errors import ConfigError, DillError
from dill_cli.losses import info_nce
from dill_cli.models import AttentionPooling, ConvVideoBackbone, EncoderConfig, TaskDomainEncoder, build_encoder

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY_VJEPA = dict(
    hidden_size=32,
    num_hidden_layers=2,
    num_attention_heads=2,
    crop_size=32,
    patch_size=8,
    frames_per_clip=4,
    tubelet_size=2,
    pred_hidden_size=16,
    pred_num_hidden_layers=1,
    pred_num_attention_heads=2,
    num_pooler_layers=1,
)




def _clips(b: int, t: int = 4, size: int = 32, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (b, t, 3, size, size), generator=g, dtype=torch.uint8)


# ----------------------------------------------------------------------------- pooling


@pytest.mark.parametrize("heads", [1, 2])
def test_pooling_shapes_and_attention_rows_sum_to_one(heads: int) -> None:
    torch.manual_seed(0)
    pool = AttentionPooling(in_dim=16, num_queries=4, out_dim=8, num_heads=heads)
    h = torch.randn(3, 10, 16)
    z, attn = pool(h, return_attention=True)
    assert z.shape == (3, 8)
    assert attn.shape == (3, heads, 4, 10)
    assert torch.allclose(attn.sum(-1), torch.ones(3, heads, 4), atol=1e-6)
    assert (attn >= 0).all()


def test_pooling_is_the_appendix_a4_formula() -> None:
    torch.manual_seed(1)
    pool = AttentionPooling(in_dim=6, num_queries=3, out_dim=5, num_heads=1, attn_dim=4, value_dim=7)
    h = torch.randn(2, 9, 6)
    wq, wk, wv = pool.w_q.weight.T, pool.w_k.weight.T, pool.w_v.weight.T  # x @ W convention
    a = torch.softmax((pool.queries @ wq) @ (h @ wk).transpose(1, 2) / math.sqrt(4), dim=-1)
    u = a @ h @ wv  # (B, R, D_p)
    expected = u.reshape(2, -1) @ pool.w_o.weight.T + pool.w_o.bias
    assert torch.allclose(pool(h), expected, atol=1e-5)


def test_pooling_ignores_padded_tokens() -> None:
    torch.manual_seed(2)
    pool = AttentionPooling(in_dim=8, num_queries=2, out_dim=4, num_heads=2)
    h = torch.randn(2, 6, 8)
    mask = torch.tensor([[True] * 6, [True] * 4 + [False] * 2])
    h2 = h.clone()
    h2[1, 4:] = 100.0  # garbage in the padded slots
    z1, attn = pool(h, key_padding_mask=mask, return_attention=True)
    z2 = pool(h2, key_padding_mask=mask)
    assert torch.allclose(z1, z2, atol=1e-5)
    assert attn[1, :, :, 4:].abs().max() == 0


# ----------------------------------------------------------------------------- backbone


def test_conv_backbone_tokens_and_input_types() -> None:
    torch.manual_seed(0)
    bb = ConvVideoBackbone(channels=8, tubelet=2)
    x = _clips(2, t=4, size=64)
    tok = bb(x)
    assert tok.shape == (2, 2 * 8 * 8, 16) and bb.out_dim == 16
    assert torch.allclose(bb(x.float() / 255.0), tok, atol=1e-5)  # float in [0, 1] == uint8
    assert bb(_clips(2, t=3, size=32)).shape == (2, 2 * 4 * 4, 16)  # odd T: last frame repeated


# ----------------------------------------------------------------------------- encoders


def _small_conv_cfg() -> EncoderConfig:
    return EncoderConfig(backbone="conv", channels=8, d_z=16, num_queries=2, num_heads=2)


def test_conv_encoder_shapes_and_branch_methods() -> None:
    torch.manual_seed(0)
    enc = build_encoder(_small_conv_cfg())
    assert isinstance(enc, TaskDomainEncoder)
    x = _clips(3)
    zt, zd = enc(x)
    assert zt.shape == (3, 16) and zd.shape == (3, 16)
    assert torch.equal(enc.encode_task(x), zt) and torch.equal(enc.encode_domain(x), zd)
    assert not torch.allclose(zt, zd)


def test_conv_branches_have_separate_parameters() -> None:
    enc = build_encoder(_small_conv_cfg())
    task = {id(p) for p in enc.task.parameters()}
    dom = {id(p) for p in enc.domain.parameters()}
    assert task and dom and not task & dom
    assert enc.task.backbone is not enc.domain.backbone


def test_encoder_deterministic_for_fixed_seed() -> None:
    x = _clips(2)
    outs = []
    for _ in range(2):
        torch.manual_seed(123)
        enc = build_encoder(_small_conv_cfg())
        outs.append((enc.state_dict(), enc(x)))
    (sd_a, (ta, da)), (sd_b, (tb, db)) = outs
    assert all(torch.equal(sd_a[k], sd_b[k]) for k in sd_a)
    assert torch.equal(ta, tb) and torch.equal(da, db)


@pytest.mark.slow
def test_info_nce_training_steps_reduce_loss() -> None:
    torch.manual_seed(0)
    enc = build_encoder(_small_conv_cfg())
    x = _clips(16, t=2, size=32, seed=1)
    g = torch.Generator().manual_seed(2)
    # task-positive stand-in: the same clip under a different brightness / noise "domain"
    noise = torch.randint(-20, 21, x.shape, generator=g)
    x_pos = (x.int() * 9 // 10 + noise).clamp(0, 255).to(torch.uint8)
    opt = torch.optim.Adam(enc.task.parameters(), lr=3e-3)
    losses = []
    for _ in range(12):
        loss = info_nce(enc.encode_task(x), enc.encode_task(x_pos), tau=0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]


def test_encoder_config_validation() -> None:
    with pytest.raises(ConfigError, match="pretrain_encoder.model.backbone"):
        EncoderConfig(backbone="resnet")
    with pytest.raises(ConfigError, match="pretrain_encoder.model.d_z"):
        EncoderConfig(d_z=0)


def test_encoder_config_is_the_params_section_and_checkpoints_load(tmp_path) -> None:
    """One dataclass: pretrain_encoder.model is what build_encoder takes, and what encoder.pt records loads back."""
    import dataclasses

    from dill_cli import config
    from dill_cli.checkpoints import save_checkpoint
    from dill_cli.train.encoder import load_encoder

    assert EncoderConfig is config.EncoderConfig
    assert config.PretrainEncoderConfig().model == EncoderConfig()
    torch.manual_seed(0)
    cfg = _small_conv_cfg()
    enc = build_encoder(cfg)
    recorded = dataclasses.asdict(cfg)
    recorded["lora_targets"] = list(recorded["lora_targets"])
    save_checkpoint(tmp_path / "encoder.pt", {"kind": "task_domain_encoder", "model": enc.state_dict(),
                                              "encoder_config": recorded})
    loaded, _ = load_encoder(tmp_path / "encoder.pt")
    assert all(torch.equal(v, enc.state_dict()[k]) for k, v in loaded.state_dict().items())


# ----------------------------------------------------------------------------- V-JEPA 2


def test_vjepa_missing_extra_is_a_one_line_dill_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from dill_cli.models.vjepa import VJEPA2LoRA, VJEPAUnavailableError

    monkeypatch.setitem(sys.modules, "peft", None)  # import peft -> ImportError
    with pytest.raises(VJEPAUnavailableError) as e:
        VJEPA2LoRA(config=TINY_VJEPA)
    assert isinstance(e.value, DillError) and "\n" not in str(e.value)


@pytest.mark.slow
def test_vjepa_unloadable_weights_offline() -> None:
    pytest.importorskip("transformers")
    pytest.importorskip("peft")
    from dill_cli.models.vjepa import VJEPAUnavailableError

    cfg = EncoderConfig(backbone="vjepa2", vjepa_model="/nonexistent/vjepa2", local_files_only=True)
    with pytest.raises(VJEPAUnavailableError) as e:
        build_encoder(cfg)
    assert "\n" not in str(e.value) and "/nonexistent/vjepa2" in str(e.value)


@pytest.mark.slow
def test_tiny_vjepa_lora_encoder() -> None:
    pytest.importorskip("transformers")
    pytest.importorskip("peft")
    torch.manual_seed(0)
    cfg = EncoderConfig(backbone="vjepa2", vjepa_config=TINY_VJEPA, d_z=8, num_queries=2, num_heads=2, lora_rank=4)
    enc = build_encoder(cfg)
    shared = enc.task.backbone.shared
    assert shared is enc.domain.backbone.shared  # one frozen V-JEPA 2, two adapters
    for n, p in shared.named_parameters():
        assert p.requires_grad == ("lora_" in n), n
    assert any(".task." in n for n, _ in shared.named_parameters() if "lora_" in n)
    assert any(".domain." in n for n, _ in shared.named_parameters() if "lora_" in n)
    heads = {id(p) for p in enc.task.pooling.parameters()} & {id(p) for p in enc.domain.pooling.parameters()}
    assert not heads

    x = _clips(2, t=4, size=24)  # resized to crop_size inside
    zt, zd = enc(x)
    assert zt.shape == (2, 8) and zd.shape == (2, 8)
    (zt.square().sum() + zd.square().sum()).backward()
    for n, p in shared.named_parameters():
        if "lora_B" in n:  # B starts at 0, so A's grad is 0 at init; B's is not
            assert p.grad is not None and p.grad.abs().sum() > 0, n
        if "lora_" not in n:
            assert p.grad is None, n

    # the adapters really route: change only the task adapter, only task tokens move
    with torch.no_grad():
        before_dom = enc.domain.backbone(x)
        for n, p in shared.named_parameters():
            if "lora_B.task" in n:
                p.add_(0.5)
        after_task, after_dom = enc.task.backbone(x), enc.domain.backbone(x)
    assert torch.allclose(after_dom, before_dom, atol=1e-6)
    assert not torch.allclose(after_task, after_dom, atol=1e-3)
