"""The frozen sentence-encoder route for instructions (``policy.text_encoder``), on a tiny
random BERT saved to disk: the loading code is the real one, only the weights are random."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from dill_cli.errors import ConfigError
from dill_cli.models.policy import PolicyConfig, build_policy
from dill_cli.models.sentence_encoder import FrozenSentenceEncoder, resolve_text_encoder
from dill_cli.models.tokenizer import Tokenizer

pytestmark = pytest.mark.usefixtures("one_torch_thread")

INSTRUCTIONS = ["pick up the red cube", "pick up the blue cube", "point at the red cube"]
TINY = dict(d_model=16, channels=8, backbone_layers=1, backbone_heads=2, d_z=8, num_queries=2, num_heads=2,
            head_layers=1, action_hidden=16, action_blocks=1, chunk=4, proprio_dim=0)


@pytest.fixture(scope="module")
def bert_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from transformers import BertConfig, BertModel, BertTokenizerFast

    d = tmp_path_factory.mktemp("tiny_bert")
    words = sorted({w for t in INSTRUCTIONS for w in t.split()})
    vocab = {w: i for i, w in enumerate(["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", *words])}
    BertTokenizerFast(vocab=vocab).save_pretrained(d)
    torch.manual_seed(0)
    cfg = BertConfig(vocab_size=5 + len(words), hidden_size=12, num_hidden_layers=1, num_attention_heads=2,
                     intermediate_size=24, max_position_embeddings=32)
    BertModel(cfg).save_pretrained(d)
    return d


def test_embeddings_are_normalised_distinct_and_independent_of_the_batch(bert_dir: Path) -> None:
    enc = FrozenSentenceEncoder(str(bert_dir))
    both = enc(INSTRUCTIONS[:2])
    assert both.shape == (2, 12) and torch.allclose(both.norm(dim=-1), torch.ones(2), atol=1e-5)
    assert not torch.allclose(both[0], both[1])
    alone = FrozenSentenceEncoder(str(bert_dir))([INSTRUCTIONS[1]])
    assert torch.equal(alone[0], both[1])
    assert not any(p.requires_grad for p in enc.model.parameters())


def test_missing_encoder_is_one_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not a model directory"):
        resolve_text_encoder(str(tmp_path / "nowhere"))
    with pytest.raises(ConfigError, match="small-backbone option"):
        PolicyConfig(backbone="qwen2_5_vl", text_encoder="minilm")


def test_policy_reads_the_instruction_through_the_frozen_encoder(bert_dir: Path) -> None:
    tok = Tokenizer.build(INSTRUCTIONS)
    cfg = PolicyConfig(**TINY, text_encoder=str(bert_dir))
    torch.manual_seed(0)
    p = build_policy(cfg, tok.vocab_size, tok.table)
    # the frozen weights stay out of the checkpoint and the optimiser
    assert not any("sentence" in k and "proj" not in k for k in p.state_dict())
    assert "backbone.sentence_proj.weight" in p.state_dict()
    images = torch.randint(0, 256, (3, 3, 32, 32), generator=torch.Generator().manual_seed(1), dtype=torch.uint8)
    ids, mask = tok.encode(INSTRUCTIONS)
    out = p.act(images[[0, 0, 0]], ids, mask)
    assert not torch.allclose(out[0], out[1]) and not torch.allclose(out[0], out[2])  # the words matter
    # a checkpoint round trip (state dict into a fresh build) acts identically
    torch.manual_seed(5)
    q = build_policy(cfg, tok.vocab_size, tok.table)
    q.load_state_dict(p.state_dict())
    assert torch.equal(q.act(images, ids, mask), p.act(images, ids, mask))
    # gradients reach the projection, never the frozen encoder; every trainable parameter gets one (DDP
    # refuses a parameter that gets none: the learned word table is unused, so it is not trainable)
    p(images, ids, mask)["actions"].sum().backward()
    assert p.backbone.sentence_proj.weight.grad is not None
    idle = [n for n, w in p.named_parameters() if w.requires_grad and w.grad is None]
    assert not idle, idle
    assert not p.backbone.word.weight.requires_grad and not p.backbone.text_pos.requires_grad
    # a grown vocabulary (finetuning on new words) keeps decoding right
    grown = tok.extend(["place the green cube"])
    p.backbone.resize_vocab(grown.vocab_size, grown.table)
    assert not p.backbone.word.weight.requires_grad  # the grown table stays out of training too
    ids2, mask2 = grown.encode(INSTRUCTIONS)
    assert torch.equal(p.act(images, ids2, mask2), p.act(images, ids, mask))
    with pytest.raises(ValueError, match="vocabulary"):
        build_policy(cfg, tok.vocab_size)
