"""Scale-out without a GPU: the paper profile, the Qwen tokenizer and a Qwen2.5-VL training step
through the trainer (a tiny random model), device selection and the simulator backend."""

from __future__ import annotations

import json
import math

import pytest
import torch
import yaml
from conftest import REPO, SMOKE, run_dill

from dill_cli.config import SECTIONS, load_section, read_params, to_dict
from dill_cli.errors import ConfigError, DataError

PAPER = REPO / "configs" / "paper.yaml"
NO_CUDA = not torch.cuda.is_available()

#: a random Qwen2.5-VL small enough for a CPU step (tests/test_policy_model.py builds the same)
TINY_QWEN = dict(
    text_config=dict(vocab_size=128, hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
                     num_key_value_heads=1, max_position_embeddings=256, bos_token_id=None, eos_token_id=None,
                     rope_parameters=dict(rope_type="default", rope_theta=10000.0, mrope_section=[2, 3, 3])),
    vision_config=dict(depth=2, hidden_size=32, intermediate_size=64, num_heads=2, patch_size=4, spatial_merge_size=2,
                       temporal_patch_size=2, out_hidden_size=32, window_size=16, fullatt_block_indexes=[1]),
    image_token_id=120, video_token_id=121, vision_start_token_id=122, vision_end_token_id=123,
)
WORDS = ["<pad>", "<unk>", "pick", "up", "the", "red", "green", "blue", "cube", "lift", "push", "pull", "stack",
         "move", "it", "to", "goal", "and", "on", "top", "of", "peg", "point", "at"]


def _keys(node, prefix=""):
    if not isinstance(node, dict):
        return {prefix}
    return {k for key, v in node.items() for k in _keys(v, f"{prefix}.{key}" if prefix else key)}


def test_paper_profile_validates_every_section_with_the_params_keys():
    """configs/paper.yaml is an overlay of params.yaml: resolved, it has every key of params.yaml."""
    resolved = {section: to_dict(load_section(section, PAPER)) for section in SECTIONS}  # strict: unknown keys raise
    default = yaml.safe_load((REPO / "params.yaml").read_text())
    for paper in (read_params(PAPER), resolved):  # the merged file, and the sections built from it
        missing = _keys(default) - _keys(paper)  # the paper profile may set more (qwen_*, entangled_*: defaults there)
        assert not missing, f"configs/paper.yaml must resolve every key of params.yaml; missing {sorted(missing)}"
    enc, pol = load_section("pretrain_encoder", PAPER).model, load_section("policy", PAPER)
    assert (enc.backbone, enc.d_z, enc.num_queries, enc.num_heads) == ("vjepa2", 4096, 8, 16)
    assert (pol.backbone, pol.d_z, pol.num_queries, pol.num_heads) == ("qwen2_5_vl", 4096, 8, 16)
    assert (pol.action_hidden, pol.action_blocks, pol.chunk, pol.head_layers) == (2048, 2, 50, 2)
    tex = load_section("augment", PAPER).textures
    assert (tex.table, tex.floor, tex.wall) == (92, 163, 604)  # the paper's pool sizes
    fin = load_section("finetune", PAPER)  # per_split merged key by key over params.yaml's: every split alike
    assert [fin.for_split(s).steps for s in ("confounded", "original", "colour_view")] == [20000] * 3


def _tiny_tokenizer(path, words=WORDS):
    transformers = pytest.importorskip("transformers")
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers

    tok = Tokenizer(models.WordLevel({w: i for i, w in enumerate(words)}, unk_token="<unk>"))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    fast = transformers.PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", unk_token="<unk>")
    fast.save_pretrained(path)
    return path


def test_hf_tokenizer_encodes_like_the_word_tokenizer_and_round_trips(tmp_path):
    from dill_cli.models.hf_tokenizer import HFTokenizer, TokenizerUnavailableError, tokenizer_from_dict
    from dill_cli.models.tokenizer import Tokenizer

    tok = HFTokenizer.load(str(_tiny_tokenizer(tmp_path / "tok")), max_len=4)
    ids, mask = tok.encode(["Pick up the red cube", "push", "a zebra"])
    assert ids.dtype == torch.long and mask.dtype == torch.bool and ids.shape == mask.shape == (3, 4)
    assert ids[0].tolist() == [2, 3, 4, 5] and mask[1].tolist() == [True, False, False, False]
    assert ids[2, :2].tolist() == [1, 1] and ids[1, 1:].tolist() == [0, 0, 0]  # unknown words, right padding
    assert tok.extend(["stack the cube"]) is tok and tok.vocab_size == len(WORDS)
    record = tok.to_dict()
    assert record["kind"] == "hf" and "cube" not in json.dumps(record)  # the path, not the vocabulary
    again = tokenizer_from_dict(record)
    assert isinstance(again, HFTokenizer) and torch.equal(again.encode(["pick up the red cube"])[0], ids[:1])
    word = Tokenizer.build(["pick up the cube"])
    assert tokenizer_from_dict(word.to_dict()) == word
    # another vocabulary at the recorded path is refused; no files is one line
    _tiny_tokenizer(tmp_path / "tok", WORDS[:-1])
    with pytest.raises(DataError, match="not the one the policy was trained with"):
        tokenizer_from_dict(record)
    with pytest.raises(TokenizerUnavailableError, match="cannot load the tokenizer of .* offline") as e:
        HFTokenizer.load(str(tmp_path / "missing"))
    assert "\n" not in str(e.value)


def test_qwen_policy_trains_through_the_trainer(smoke_encoders, tmp_path):
    pytest.importorskip("peft")
    from dill_cli.models.hf_tokenizer import HFTokenizer
    from dill_cli.train.policy import run_dir, run_pretrain_policy
    from dill_cli.inference import read_policy

    tok_dir = _tiny_tokenizer(tmp_path / "qwen")
    sets = [f"pretrain_policy.data_dir={smoke_encoders}",
            f"pretrain_policy.encoder={smoke_encoders / 'encoder' / 'encoder.pt'}",
            f"pretrain_policy.out_dir={tmp_path / 'policy'}", f"pretrain_policy.reports_dir={tmp_path / 'reports'}",
            "pretrain_policy.steps=1", "policy.backbone=qwen2_5_vl", "policy.keypoints=0", f"policy.qwen_model={tok_dir}",
            f"policy.qwen_config={json.dumps(TINY_QWEN)}", "policy.qwen_image_size=16", "policy.lora_rank=4"]
    cfg, model_cfg = load_section("pretrain_policy", SMOKE, sets), load_section("policy", SMOKE, sets)
    torch.manual_seed(0)
    m = run_pretrain_policy(cfg, model_cfg, "dill", device="cpu")
    assert m["terms"] == ["act", "dis", "look"] and all(math.isfinite(v) for v in m["final"].values())
    model, tok, _, meta = read_policy(run_dir(cfg, "dill", None) / "policy.pt")
    assert isinstance(tok, HFTokenizer) and tok.name_or_path == str(tok_dir)
    assert type(model.backbone).__name__ == "QwenVLBackbone" and meta["model_config"]["backbone"] == "qwen2_5_vl"


@pytest.mark.slow
@pytest.mark.skipif(not NO_CUDA, reason="checks the error of a machine without CUDA")
def test_cuda_without_cuda_is_one_line(tmp_path):
    from dill_cli.data.collect import resolve_sim_backend
    from dill_cli.devices import resolve_device

    assert resolve_device("auto").type == "cpu" and resolve_device("cpu").type == "cpu"
    with pytest.raises(ConfigError, match="CUDA is not available"):
        resolve_device("cuda")
    with pytest.raises(ConfigError, match="unknown device 'tpu'"):
        resolve_device("tpu")
    assert resolve_sim_backend("auto") == resolve_sim_backend("cpu") == "cpu"
    with pytest.raises(ConfigError, match="the gpu backend needs CUDA"):
        resolve_sim_backend("gpu")
    r = run_dill("pretrain-encoder", "--device", "cuda", "--params", str(SMOKE), cwd=tmp_path)
    assert r.returncode == 2 and "CUDA is not available" in r.stderr and "Traceback" not in r.stderr


def test_collect_cpu_backend_plans_the_cpu_jobs():
    from dill_cli.data.collect import plan_jobs

    cfg = load_section("collect", SMOKE)
    assert cfg.sim_backend == "cpu" and {j.render_backend for j in plan_jobs(cfg, "source")} == {"cpu"}
    with pytest.raises(ConfigError, match="collect.sim_backend"):
        load_section("collect", SMOKE, ["collect.sim_backend=vulkan"])
