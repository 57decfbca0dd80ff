"""The DILL policy: tokenizer, small VL backbone, latent/action heads, L_policy, tiny Qwen2.5-VL + LoRA."""

from __future__ import annotations


import pytest
import torch

from dill_cli.errors import ConfigError, DataError
from dill_cli.interface import ACTION_DIM
from dill_cli.models.heads import ActionHead, AttentiveLatentHead
from dill_cli.models.policy import DillPolicy, LossWeights, PolicyConfig, build_policy, policy_loss
from dill_cli.models.tokenizer import PAD_ID, UNK_ID, Tokenizer
from dill_cli.models.vl_backbone import SmallVLBackbone

pytestmark = pytest.mark.usefixtures("one_torch_thread")

INSTRUCTIONS = [f"{verb} the {c} cube" for verb in ("pick up", "point at") for c in ("red", "green", "blue")]
# Small enough for a fast test, large enough to exercise every path (2-layer heads, 2 blocks).
TINY = dict(d_model=32, channels=8, backbone_heads=2, d_z=16, num_queries=2, num_heads=2, action_hidden=32, chunk=4,
            proprio_dim=0)




@pytest.fixture(scope="module")
def tok() -> Tokenizer:
    return Tokenizer.build(INSTRUCTIONS)


def _batch(tok: Tokenizer, b: int = 4, size: int = 32, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    images = torch.randint(0, 256, (b, 3, size, size), generator=g, dtype=torch.uint8)
    ids, mask = tok.encode([INSTRUCTIONS[i % len(INSTRUCTIONS)] for i in range(b)])
    return images, ids, mask


def _policy(tok: Tokenizer, seed: int = 0, **kw) -> DillPolicy:
    torch.manual_seed(seed)
    return build_policy(PolicyConfig(**{**TINY, **kw}), tok.vocab_size)


# ---------------------------------------------------------------- tokenizer


def test_tokenizer_encode_and_round_trip(tok: Tokenizer) -> None:
    ids, mask = tok.encode(["Pick up the RED cube!", "point at mauve", ""])
    assert ids.dtype == torch.long and mask.dtype == torch.bool and ids.shape == (3, 5)
    assert mask.sum(1).tolist() == [5, 3, 0]
    assert (ids[~mask] == PAD_ID).all() and ids[1, 2] == UNK_ID
    assert tok.decode(ids)[0] == "pick up the red cube"
    again = Tokenizer.from_dict(tok.to_dict())
    assert again == tok
    assert torch.equal(again.encode(INSTRUCTIONS)[0], tok.encode(INSTRUCTIONS)[0])
    # Vocabulary ids do not depend on the order instructions were seen in.
    assert Tokenizer.build(reversed(INSTRUCTIONS)) == tok
    with pytest.raises(DataError):
        Tokenizer.from_dict({"kind": "bpe"})
    with pytest.raises(TypeError):
        tok.encode("pick up the red cube")


def test_tokenizer_truncates() -> None:
    t = Tokenizer.build(["a b c d e"], max_len=3)
    assert t.encode(["a b c d e"])[0].shape == (1, 3)


# ---------------------------------------------------------------- heads


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_attentive_latent_head_shapes_and_mask(layers: int) -> None:
    torch.manual_seed(0)
    head = AttentiveLatentHead(in_dim=24, d_z=10, num_queries=3, num_heads=2, num_layers=layers)
    h = torch.randn(2, 7, 24)
    mask = torch.ones(2, 7, dtype=torch.bool)
    mask[:, 5:] = False
    z = head(h, mask)
    assert z.shape == (2, 10)
    # Padded tokens are ignored: changing them leaves the latent unchanged.
    h2 = h.clone()
    h2[:, 5:] = 100.0
    torch.testing.assert_close(head(h2, mask), z)


def test_action_head_shape() -> None:
    head = ActionHead(in_dim=12, chunk=5, hidden=16, num_blocks=2)
    assert head(torch.randn(3, 12)).shape == (3, 5, ACTION_DIM)
    assert len(head.blocks) == 2


def test_small_backbone_tokens(tok: Tokenizer) -> None:
    torch.manual_seed(0)
    bb = SmallVLBackbone(tok.vocab_size, d_model=32, channels=8, num_heads=2, proprio_dim=9)
    images, ids, mask = _batch(tok, b=2, size=64)
    tokens, valid = bb(images, ids, mask, torch.randn(2, 9))
    assert tokens.shape == (2, 64 + ids.shape[1] + 1, 32) and valid.shape == tokens.shape[:2]
    assert valid[:, :64].all() and valid[:, -1].all() and torch.equal(valid[:, 64:-1], mask)
    with pytest.raises(ValueError, match="proprio"):
        bb(images, ids, mask)


def test_small_backbone_image_stride(tok: Tokenizer) -> None:
    """image_stride 12 puts a 96 px image in the 8 x 8 patch grid of a 64 px one at stride 8, and
    refuses images that are not its multiples; the default grid keeps its parameters."""
    torch.manual_seed(0)
    bb = SmallVLBackbone(tok.vocab_size, d_model=32, channels=8, num_heads=2, image_stride=12)
    images, ids, mask = _batch(tok, b=2, size=96)
    tokens, valid = bb(images, ids, mask)
    assert tokens.shape == (2, 64 + ids.shape[1], 32) and valid[:, :64].all()
    with pytest.raises(ValueError, match="multiple of 12"):
        bb(*_batch(tok, b=2, size=64))
    default = SmallVLBackbone(tok.vocab_size, d_model=32, channels=8, num_heads=2)
    assert default.cnn.down[0].kernel_size == (3, 3) and default.cnn.down[0].stride == (2, 2)
    assert bb.cnn.down[0].kernel_size == (3, 3) and bb.cnn.down[0].stride == (3, 3)
    with pytest.raises(ConfigError, match="image_stride"):
        PolicyConfig(image_stride=10)


# ---------------------------------------------------------------- policy


@pytest.mark.parametrize(
    "lookahead, current, cond_dim", [(True, True, 32), (False, True, 16), (True, False, 16), (False, False, 32)]
)
def test_policy_outputs(tok: Tokenizer, lookahead: bool, current: bool, cond_dim: int) -> None:
    p = _policy(tok, use_lookahead=lookahead, use_current_head=current)
    out = p(*_batch(tok))
    assert out["actions"].shape == (4, 4, ACTION_DIM)
    assert out["cond"].shape == (4, cond_dim)  # no head: the masked mean of d_model=32 tokens
    assert (out["z_look"] is not None) == lookahead and (out["z_curr"] is not None) == current
    for z in (out["z_look"], out["z_curr"]):
        assert z is None or z.shape == (4, 16)
    assert (p.lookahead is not None) == lookahead and (p.current is not None) == current


def test_policy_config_validation() -> None:
    with pytest.raises(ConfigError):
        PolicyConfig(backbone="resnet")
    with pytest.raises(ConfigError):
        PolicyConfig(d_z=0)
    with pytest.raises(ConfigError, match="vocab_size"):
        build_policy(PolicyConfig())


def test_policy_config_is_the_policy_section() -> None:
    """One dataclass: the params section is what build_policy takes (no conversion)."""
    from dill_cli import config

    assert PolicyConfig is config.PolicyConfig and config.SECTIONS["policy"] is PolicyConfig


def test_checkpoint_without_newer_keys_loads(tok: Tokenizer, tmp_path) -> None:
    """policy.pt records the architecture as a dict: one written before a key existed loads with the
    key's default, and a list where a tuple is recorded is read back as the tuple."""
    import numpy as np

    from dill_cli.data.action_stats import ActionStats
    from dill_cli.inference import read_policy, save_policy

    p = _policy(tok)
    save_policy(tmp_path / "new.pt", p, tok, ActionStats.from_actions(np.random.default_rng(0).normal(size=(16, 7))),
                variant="dill", stage="pretrain", split=None, resolution=32, replan_every=4)
    ck = torch.load(tmp_path / "new.pt", weights_only=False)
    for key in ("keypoints", "text_encoder", "action_bins", "action_range", "image_stride"):  # newer than the first checkpoints
        del ck["policy_config"][key]
    ck["policy_config"]["lora_targets"] = list(ck["policy_config"]["lora_targets"])
    torch.save(ck, tmp_path / "old.pt")
    model, _, _, meta = read_policy(tmp_path / "old.pt")
    assert model.cfg == p.cfg and meta["variant"] == "dill"
    assert all(torch.equal(v, p.state_dict()[k]) for k, v in model.state_dict().items())


def test_loss_terms_present_as_configured(tok: Tokenizer) -> None:
    p = _policy(tok)
    out = p(*_batch(tok))
    a, zt, zd = torch.randn(4, 4, 7), torch.randn(4, 16), torch.randn(4, 24)
    assert set(policy_loss(out, a, zt, zd)) == {"loss", "act", "look", "dis"}
    assert set(policy_loss(out, a)) == {"loss", "act"}
    assert set(policy_loss(out, a, zt, zd, LossWeights(l_look=0.0))) == {"loss", "act", "dis"}
    assert set(policy_loss(out, a, zt, zd, LossWeights(l_dis=0.0))) == {"loss", "act", "look"}
    terms = policy_loss(out, a, zt, zd, LossWeights(l_act=2.0, l_look=0.5, l_dis=3.0))
    torch.testing.assert_close(terms["loss"], 2.0 * terms["act"] + 0.5 * terms["look"] + 3.0 * terms["dis"])
    # L_act = 1/K_a sum_k ||a_hat_k - a_k||_1: summed over the 7 dims, averaged over steps and batch.
    torch.testing.assert_close(terms["act"], (out["actions"] - a).abs().sum(-1).mean())
    # A target for a head the variant does not have is a config mismatch, not a silent skip.
    no_la = _policy(tok, use_lookahead=False)(*_batch(tok))
    with pytest.raises(ValueError, match="Lookahead"):
        policy_loss(no_la, a, zt, zd)
    assert set(policy_loss(no_la, a, None, zd)) == {"loss", "act", "dis"}
    # L_dis's direct estimator (beyond the paper) on the same halves
    from dill_cli.losses import cross_correlation

    direct = policy_loss(out, a, zt, zd, LossWeights(dis_estimator="cross_correlation"))
    torch.testing.assert_close(direct["dis"], cross_correlation(out["z_curr"], zd))
    with pytest.raises(ValueError, match="estimator"):
        policy_loss(out, a, zt, zd, LossWeights(dis_estimator="hsic"))


def test_gradients_reach_policy_not_targets(tok: Tokenizer) -> None:
    p = _policy(tok)
    zt = torch.randn(4, 16, requires_grad=True)
    zd = torch.randn(4, 16, requires_grad=True)
    terms = policy_loss(p(*_batch(tok)), torch.randn(4, 4, 7), zt, zd)
    terms["loss"].backward()
    assert zt.grad is None and zd.grad is None  # stop-gradient on the encoder targets
    for part in (p.backbone.cnn, p.backbone.encoder, p.backbone.word, p.lookahead, p.current, p.action_head):
        grads = [q.grad for q in part.parameters() if q.requires_grad]
        assert grads and all(g is not None for g in grads)
        assert any(g.abs().sum() > 0 for g in grads)
    # Each alignment term trains its own head: L_look reaches the Lookahead Predictor only
    # through z_look, L_dis the Current Representation Head through z_curr.
    p.zero_grad()
    policy_loss(p(*_batch(tok)), torch.randn(4, 4, 7), zt, None, LossWeights(l_act=0.0))["loss"].backward()
    assert all(q.grad is None or q.grad.abs().sum() == 0 for q in p.current.parameters())
    assert any(q.grad is not None and q.grad.abs().sum() > 0 for q in p.lookahead.parameters())


def test_determinism(tok: Tokenizer) -> None:
    batch = _batch(tok)
    o1, o2 = _policy(tok, seed=3)(*batch), _policy(tok, seed=3)(*batch)
    for k in ("actions", "z_look", "z_curr", "cond"):
        assert torch.equal(o1[k], o2[k])
    assert not torch.equal(_policy(tok, seed=4)(*batch)["actions"], o1["actions"])


def test_training_reduces_action_l1(tok: Tokenizer) -> None:
    p = _policy(tok)
    images, ids, mask = _batch(tok, b=8)
    g = torch.Generator().manual_seed(1)
    target = torch.randn(8, 4, 7, generator=g) * 0.5
    zt, zd = torch.randn(8, 16, generator=g), torch.randn(8, 16, generator=g)
    sg = torch.Generator().manual_seed(0)
    opt = torch.optim.AdamW(p.parameters(), lr=3e-3)
    first = None
    for _ in range(30):
        terms = policy_loss(p(images, ids, mask), target, zt, zd, LossWeights(sigreg_directions=32), generator=sg)
        opt.zero_grad()
        terms["loss"].backward()
        opt.step()
        first = terms["act"].item() if first is None else first
    assert terms["act"].item() < 0.5 * first


def test_inference_needs_no_encoder(tok: Tokenizer) -> None:
    p = _policy(tok).eval()
    images, ids, mask = _batch(tok, b=1)
    chunk = p.act(images, ids, mask)
    assert chunk.shape == (1, 4, ACTION_DIM) and not chunk.requires_grad
    # The frozen Task-Domain Encoder is never part of the policy: not imported, not held.
    import inspect

    import dill_cli.models.heads as heads
    import dill_cli.models.policy as policy_module
    import dill_cli.models.vl_backbone as vl

    for module in (policy_module, heads, vl):
        assert "models.encoders" not in inspect.getsource(module)
    assert not any(type(m).__name__ in ("VideoEncoder", "TaskDomainEncoder") for m in p.modules())


# ---------------------------------------------------------------- Qwen2.5-VL + LoRA (optional extra)

TINY_QWEN = dict(
    text_config=dict(
        vocab_size=128, hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
        num_key_value_heads=1, max_position_embeddings=256, bos_token_id=None, eos_token_id=None,
        rope_parameters=dict(rope_type="default", rope_theta=10000.0, mrope_section=[2, 3, 3]),
    ),
    vision_config=dict(
        depth=2, hidden_size=32, intermediate_size=64, num_heads=2, patch_size=4, spatial_merge_size=2,
        temporal_patch_size=2, out_hidden_size=32, window_size=16, fullatt_block_indexes=[1],
    ),
    image_token_id=120, video_token_id=121, vision_start_token_id=122, vision_end_token_id=123,
)


def test_qwen_missing_weights_is_one_line_error() -> None:
    pytest.importorskip("transformers")
    pytest.importorskip("peft")
    from dill_cli.models.qwen_vl import QwenVLUnavailableError

    with pytest.raises(QwenVLUnavailableError, match="cannot load Qwen2.5-VL weights") as e:
        build_policy(PolicyConfig(backbone="qwen2_5_vl", qwen_model="/nonexistent/qwen", local_files_only=True))
    assert "\n" not in str(e.value)


def test_tiny_qwen_lora_policy() -> None:
    pytest.importorskip("transformers")
    pytest.importorskip("peft")
    torch.manual_seed(0)
    cfg = PolicyConfig(backbone="qwen2_5_vl", qwen_config=TINY_QWEN, qwen_image_size=16, lora_rank=4, proprio_dim=3,
                       **{k: v for k, v in TINY.items() if k not in ("d_model", "channels", "backbone_heads", "proprio_dim")})
    p = build_policy(cfg)
    ids = torch.randint(0, 100, (3, 5))  # text ids made directly: no tokenizer download
    mask = torch.ones(3, 5, dtype=torch.bool)
    mask[1, 3:] = False
    images = torch.randint(0, 256, (3, 3, 32, 32), dtype=torch.uint8)
    out = p(images, ids, mask, torch.randn(3, 3))
    assert out["actions"].shape == (3, 4, ACTION_DIM) and out["z_look"].shape == (3, 16)
    trainable = {n for n, q in p.named_parameters() if q.requires_grad}
    vlm_trainable = {n for n in trainable if n.startswith("backbone.vlm.")}
    assert vlm_trainable and all(".lora_" in n for n in vlm_trainable)
    assert all(n.startswith(("backbone.vlm.", "backbone.proprio.", "lookahead.", "current.", "action_head."))
               for n in trainable)
    policy_loss(out, torch.randn(3, 4, 7), torch.randn(3, 16), torch.randn(3, 8))["loss"].backward()
    lora_b = [q.grad for n, q in p.named_parameters() if ".lora_B." in n]
    assert lora_b and all(g is not None and g.abs().sum() > 0 for g in lora_b)
    assert all(q.grad is None for n, q in p.named_parameters() if not q.requires_grad)


def test_qwen_pixel_rows_match_the_image_processor() -> None:
    transformers = pytest.importorskip("transformers")
    pytest.importorskip("peft")
    from dill_cli.models.qwen_vl import QwenVLBackbone

    bb = QwenVLBackbone(config=TINY_QWEN, image_size=16, lora_rank=2)
    img = torch.randint(0, 256, (16, 16, 3), generator=torch.Generator().manual_seed(0), dtype=torch.uint8)
    proc = transformers.Qwen2VLImageProcessor(patch_size=4, merge_size=2, temporal_patch_size=2, do_resize=False)
    ref = proc(images=[img.numpy()], return_tensors="pt")
    rows, grid = bb.pixel_rows(img.permute(2, 0, 1)[None])
    assert torch.equal(grid, ref["image_grid_thw"])
    torch.testing.assert_close(rows, ref["pixel_values"], atol=1e-5, rtol=1e-5)


def test_keypoint_tokens_and_grounding_loss(tok: Tokenizer) -> None:
    p = _policy(tok, keypoints=4, proprio_dim=0)
    images, ids, mask = _batch(tok, b=6)
    out = p(images, ids, mask)
    assert out["keypoints"].shape == (6, 4, 2) and out["keypoints"].abs().max() <= 1.0
    assert _policy(tok)(images, ids, mask)["keypoints"] is None
    target = torch.full((6, 2, 2), 0.5)
    valid = torch.tensor([[True, True]] * 4 + [[True, False], [False, False]])
    acts = torch.zeros(6, 4, 7)
    terms = policy_loss(out, acts, weights=LossWeights(l_ground=1.0), target_ground=target, ground_valid=valid)
    err = (out["keypoints"][:, :2] - 0.5).abs().sum(-1)
    assert torch.allclose(terms["ground"], err[valid].mean())
    with pytest.raises(ValueError, match="grounding targets"):
        policy_loss(out, acts, weights=LossWeights(l_ground=1.0), target_ground=torch.zeros(6, 5, 2))
    with pytest.raises(ValueError, match="keypoints"):
        policy_loss(_policy(tok)(images, ids, mask), acts, weights=LossWeights(l_ground=1.0), target_ground=target)
    # the grounding term trains the first keypoint towards the target position
    opt = torch.optim.AdamW(p.parameters(), lr=1e-2)
    first = terms["ground"].item()
    for _ in range(40):
        t = policy_loss(p(images, ids, mask), acts, weights=LossWeights(l_act=0.0, l_ground=1.0),
                        target_ground=target[:, :1])
        opt.zero_grad()
        t["loss"].backward()
        opt.step()
    assert t["ground"].item() < 0.5 * first
