"""The DILL policy (paper Sec. 3.3, Appendix A.3-A.5) and its objective L_policy.

    H = M(o_t, l)                        vision-language backbone tokens
    z_look = P_look(H), z_curr = P_curr(H)  two AttentiveLatentHeads (separate parameters)
    a_hat = A([z_look; z_curr])          MLP-ResNet action head -> (K_a, 7) chunk

    L_policy = l_act L_act + l_look InfoNCE(z_look, sg(E_task(o+)))
             + l_dis SIGReg([z_curr; sg(E_dom(o+))])

The Task-Domain Encoder is frozen and never used at inference, so this module neither
imports nor holds it: the trainer passes its precomputed (cached) latents to
``policy_loss`` as targets.

Variants switch parts off: ``use_lookahead=False`` drops the Lookahead Predictor (the
action head then reads z_curr alone); ``use_current_head=False`` drops the Current
Representation Head (the action head reads z_look, or the masked mean of the tokens when
both heads are off: a plain BC policy); a loss term is skipped when its weight is 0 or its
target is not given.

The architecture is :class:`dill_cli.config.PolicyConfig` (re-exported here): the ``policy``
section of ``params.yaml`` itself.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn

from dill_cli.config import LossWeights, PolicyConfig  # PolicyConfig: the policy section, checked on construction
# LossWeights: L_policy's weights, defined once in dill_cli.config (the training sections' fields), re-exported
from dill_cli.errors import ConfigError
from dill_cli.interface import ACTION_DIM
from dill_cli.losses import dis_loss, info_nce
from dill_cli.models.heads import ActionHead, AttentiveLatentHead
from dill_cli.models.vl_backbone import SmallVLBackbone
from dill_cli.names import POLICY_BACKBONES  # the list lives in the leaf module dill_cli.config validates with

__all__ = ["PolicyConfig", "DillPolicy", "build_policy", "LossWeights", "policy_loss", "POLICY_BACKBONES"]


def _masked_mean(tokens: Tensor, mask: Tensor) -> Tensor:
    w = mask.to(tokens.dtype).unsqueeze(-1)
    return (tokens * w).sum(1) / w.sum(1).clamp_min(1.0)


class DillPolicy(nn.Module):
    """Backbone + optional Lookahead Predictor / Current Representation Head + action head.

    ``backbone(images, ids, mask, proprio) -> (tokens (B, N, out_dim), valid (B, N))``.
    """

    def __init__(self, cfg: PolicyConfig, backbone: nn.Module) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = backbone
        d = int(backbone.out_dim)

        def head() -> AttentiveLatentHead:
            return AttentiveLatentHead(d, cfg.d_z, cfg.num_queries, cfg.num_heads, cfg.head_layers)

        self.lookahead = head() if cfg.use_lookahead else None
        self.current = head() if cfg.use_current_head else None
        cond_dim = cfg.cond_dim if cfg.cond_dim > 0 else d
        self.action_head = ActionHead(cond_dim, cfg.chunk, cfg.action_hidden, cfg.action_blocks, ACTION_DIM,
                                      bins=cfg.action_bins, value_range=cfg.action_range)

    def forward(self, images: Tensor, ids: Tensor, mask: Tensor, proprio: Tensor | None = None) -> dict[str, Tensor | None]:
        """images (B, 3, H, W) uint8, ids/mask (B, L), proprio (B, P) or None ->
        ``actions`` (B, K_a, 7), ``z_look`` / ``z_curr`` (B, d_z) or None, ``cond`` (the
        action head's input, (B, cond_dim)), ``keypoints`` (B, K, 2) or None (the small
        backbone's spatial-softmax positions; the first is the grounding loss's)."""
        tokens, valid = self.backbone(images, ids, mask, proprio)
        z_look = self.lookahead(tokens, valid) if self.lookahead is not None else None
        z_curr = self.current(tokens, valid) if self.current is not None else None
        parts = [z for z in (z_look, z_curr) if z is not None]
        cond = torch.cat(parts, dim=1) if parts else _masked_mean(tokens, valid)
        keypoints = getattr(self.backbone, "last_keypoints", None) if self.cfg.keypoints else None
        head, logits = self.action_head, None
        if head.bins:
            logits = head.logits(cond)
            actions = head.decode(logits)
        else:
            actions = head(cond)
        return {"actions": actions, "action_logits": logits, "action_values": head.bin_values, "z_look": z_look,
                "z_curr": z_curr, "cond": cond, "keypoints": keypoints}

    @torch.no_grad()
    def act(self, images: Tensor, ids: Tensor, mask: Tensor, proprio: Tensor | None = None) -> Tensor:
        """Inference: the action chunk (B, K_a, 7) only (no encoder, no loss)."""
        return self.forward(images, ids, mask, proprio)["actions"]


def build_policy(cfg: PolicyConfig, vocab_size: int | None = None, vocabulary: list[str] | None = None) -> DillPolicy:
    """Build the policy for ``cfg``; the small backbone needs the tokenizer's ``vocab_size``
    (and with a frozen ``text_encoder`` its id -> word ``vocabulary``, ``Tokenizer.table``).

    Raises:
        ConfigError: small backbone without a vocabulary size.
        QwenVLUnavailableError: the qwen2_5_vl backbone without the extra or its weights.
    """
    if cfg.backbone == "small":
        if vocab_size is None:
            raise ConfigError("the small policy backbone needs the tokenizer's vocab_size")
        backbone: nn.Module = SmallVLBackbone(
            vocab_size, d_model=cfg.d_model, channels=cfg.channels, num_layers=cfg.backbone_layers,
            num_heads=cfg.backbone_heads, max_text_len=cfg.max_text_len, proprio_dim=cfg.proprio_dim,
            keypoints=cfg.keypoints, text_encoder=cfg.text_encoder, vocabulary=vocabulary,
            image_stride=cfg.image_stride,
        )
    else:
        from dill_cli.models.qwen_vl import QwenVLBackbone  # keeps the extra optional

        backbone = QwenVLBackbone(
            model=cfg.qwen_model, config=cfg.qwen_config, image_size=cfg.qwen_image_size,
            lora_rank=cfg.lora_rank, lora_alpha=cfg.lora_alpha, lora_dropout=cfg.lora_dropout,
            lora_targets=cfg.lora_targets, local_files_only=cfg.local_files_only, proprio_dim=cfg.proprio_dim,
            dtype=getattr(torch, cfg.qwen_dtype),
        )
    return DillPolicy(cfg, backbone)


def action_l1(pred: Tensor, target: Tensor, valid: Tensor | None = None) -> Tensor:
    """L_act: 1/K_a sum_k ||a_hat_k - a_k||_1 (summed over the action dims), batch mean.

    ``valid`` (B, K_a) bool, optional: steps past an episode's end are left out, each
    chunk averaged over its valid steps.
    """
    if pred.shape != target.shape:
        raise ValueError(f"action chunk shapes differ: predicted {tuple(pred.shape)}, target {tuple(target.shape)}")
    per_step = (pred - target.to(pred.dtype)).abs().sum(-1)  # (B, K_a)
    if valid is None:
        return per_step.mean()
    w = valid.to(per_step.dtype)
    return ((per_step * w).sum(1) / w.sum(1).clamp_min(1.0)).mean()


def action_ce(logits: Tensor, values: Tensor, target: Tensor, valid: Tensor | None = None) -> Tensor:
    """L_act of a categorical head: cross-entropy of the value nearest each target action
    (clipped to the head's range), summed over the action dims and averaged like
    :func:`action_l1` (over a chunk's valid steps, then the batch).

    ``logits`` (B, K_a, 7, bins), ``values`` (bins,) evenly spaced, ``target`` (B, K_a, 7).
    """
    if logits.shape[:-1] != target.shape:
        raise ValueError(f"action logits {tuple(logits.shape)} do not match the target chunk {tuple(target.shape)}")
    lo, hi, n = values[0], values[-1], values.shape[0]
    idx = ((target.to(values.dtype).clamp(lo, hi) - lo) / (hi - lo) * (n - 1)).round().long()
    per_step = nn.functional.cross_entropy(logits.flatten(0, 2), idx.flatten(), reduction="none")
    per_step = per_step.view(target.shape).sum(-1)  # (B, K_a)
    if valid is None:
        return per_step.mean()
    w = valid.to(per_step.dtype)
    return ((per_step * w).sum(1) / w.sum(1).clamp_min(1.0)).mean()


def policy_loss(
    out: dict[str, Tensor | None],
    target_actions: Tensor,
    target_task_latent: Tensor | None = None,
    target_domain_latent: Tensor | None = None,
    weights: LossWeights | None = None,
    *,
    action_valid: Tensor | None = None,
    target_ground: Tensor | None = None,
    ground_valid: Tensor | None = None,
    generator: torch.Generator | None = None,
    gather: Callable[[Tensor], Tensor] | None = None,
) -> dict[str, Tensor]:
    """L_policy and its terms (paper Eq. 8-10 / Appendix A.3).

    Args:
        out: ``DillPolicy.forward``'s dict.
        target_actions: (B, K_a, 7) expert chunk.
        target_task_latent: E_task(o+) (B, d_z), precomputed; enables ``look``.
        target_domain_latent: E_dom(o+) (B, D), precomputed; enables ``dis``.
        weights: the terms' weights and hyper-parameters (:class:`dill_cli.config.LossWeights`, the
            policy training sections' own fields; None: its defaults, params.yaml's values).
        action_valid: optional (B, K_a) mask of real (not padded) action steps.
        target_ground, ground_valid: image positions (B, J, 2) in o_t of J objects and
            where they are known (B, J); ``ground`` is the mean L1 distance of keypoint j
            to object j (the small backbone's grounding auxiliary, not part of the paper's
            objective: a from-scratch CPU backbone has no pretrained grounding).
        generator: SIGReg's direction RNG (pass a seeded generator: directions are then
            resampled every call).
        gather: data-parallel training (``dill_cli.train.distributed.Dist.gather``):
            concatenates every rank's rows, so that InfoNCE's negatives and SIGReg's
            statistics are the global batch's; the per-sample L1 term stays local.

    Returns:
        ``loss`` (the weighted sum) and the unweighted terms present: ``act``, ``look``,
        ``dis``, ``ground``. Targets are detached (stop-gradient): no gradient reaches the encoder.

    Raises:
        ValueError: a target is given with a positive weight but the policy has no head
            to align with it (a variant/config mismatch, never silently skipped).
    """
    weights = weights if weights is not None else LossWeights()
    terms: dict[str, Tensor] = {}
    total = None
    g = gather if gather is not None else (lambda x: x)

    def add(name: str, weight: float, value: Tensor) -> None:
        nonlocal total
        terms[name] = value
        total = weight * value if total is None else total + weight * value

    if weights.l_act:
        if out.get("action_logits") is not None:  # a categorical head: cross-entropy, not L1
            act = action_ce(out["action_logits"], out["action_values"], target_actions, action_valid)
        else:
            act = action_l1(out["actions"], target_actions, action_valid)
        add("act", weights.l_act, act)
    if weights.l_look and target_task_latent is not None:
        if out.get("z_look") is None:
            raise ValueError("a lookahead target was given but the policy has no Lookahead Predictor (use_lookahead)")
        add("look", weights.l_look, info_nce(g(out["z_look"]), g(target_task_latent.detach()), weights.tau))
    if weights.l_dis and target_domain_latent is not None:
        if out.get("z_curr") is None:
            raise ValueError("a domain latent was given but the policy has no Current Representation Head")
        z_curr = out["z_curr"]
        u = g(torch.cat([z_curr, target_domain_latent.detach().to(z_curr.dtype)], dim=1))
        add("dis", weights.l_dis, dis_loss(u[:, :z_curr.shape[1]], u[:, z_curr.shape[1]:], weights.dis_estimator,
                                           num_directions=weights.sigreg_directions, sigma=weights.sigreg_sigma,
                                           generator=generator))
    if weights.l_ground and target_ground is not None:
        if out.get("keypoints") is None:
            raise ValueError("a grounding target was given but the policy has no keypoints (policy.keypoints)")
        j = target_ground.shape[1]
        if j > out["keypoints"].shape[1]:
            raise ValueError(f"{j} grounding targets but the policy has {out['keypoints'].shape[1]} keypoints")
        w = ground_valid if ground_valid is not None else torch.ones(target_ground.shape[:2], dtype=torch.bool)
        w = w.to(out["keypoints"].dtype)
        err = (out["keypoints"][:, :j] - target_ground.to(w.dtype)).abs().sum(-1)  # (B, J)
        # gathered: the valid count differs between ranks, so the mean must be the global batch's
        err, w = g(err), g(w)
        add("ground", weights.l_ground, (err * w).sum() / w.sum().clamp_min(1.0))
    if total is None:
        raise ValueError("policy_loss has no term to compute: every weight is 0 or every target missing")
    terms["loss"] = total
    return terms
