"""The policy's inference side: self-contained checkpoints and the inference-time policy object.

It sits below ``eval/``, ``probe/``, ``remote/`` and ``report/`` and imports nothing of the
training code or the training-data pipeline (models, the tokenizer, the action statistics
and the checkpoint file layer only), so that loading a policy never loads a trainer.

``policy.pt`` holds everything inference needs and nothing it does not: the weights, the
architecture (``dill_cli.config.PolicyConfig``, the ``policy`` section, as a dict), the
instruction tokenizer, the action normalisation statistics, the variant, the stage and split
it was trained on, and how to execute it (``replan_every``). The Task-Domain Encoder is *not* in it: it is a training-time target
only (paper Sec. 3.3).

:func:`load_policy` gives a :class:`LoadedPolicy`, a :class:`~dill_cli.interface.ChunkPolicy`
(``reset()`` / ``predict_chunk(observation, instruction)`` in raw action units);
:func:`load_controller` wraps it in :class:`~dill_cli.interface.RecedingHorizon`, the same
``reset()`` / ``act()`` interface the scripted experts run with.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dill_cli.checkpoints import POLICY_KIND, load_checkpoint, save_checkpoint
from dill_cli.config import PolicyConfig
from dill_cli.data.action_stats import ActionStats
from dill_cli.devices import resolve_device
from dill_cli.errors import DataError
from dill_cli.interface import Observation, RecedingHorizon
from dill_cli.models.policy import DillPolicy, build_policy
from dill_cli.models.tokenizer import Tokenizer

__all__ = ["POLICY_KIND", "save_policy", "read_policy", "load_policy", "load_controller", "LoadedPolicy"]


def save_policy(path: str | Path, model: DillPolicy, tokenizer: Tokenizer, stats: ActionStats, *,
                variant: str, stage: str, split: str | None, resolution: int, replan_every: int,
                extra: dict[str, Any] | None = None) -> None:
    """Write the self-contained checkpoint (atomically)."""
    save_checkpoint(path, {
        "kind": POLICY_KIND, "model": model.state_dict(), "policy_config": dataclasses.asdict(model.cfg),
        "tokenizer": tokenizer.to_dict(), "action_stats": stats.to_dict(), "variant": variant, "stage": stage,
        "split": split, "resolution": int(resolution), "replan_every": int(replan_every), **(extra or {}),
    })


def _checkpoint_policy_config(d: dict[str, Any]) -> PolicyConfig:
    """The architecture a ``policy.pt`` recorded (keys it lacks, newer than the checkpoint, take their defaults)."""
    d = dict(d)
    if d.get("lora_targets") is not None:
        d["lora_targets"] = tuple(d["lora_targets"])
    return PolicyConfig(**d)


def read_policy(path: str | Path) -> tuple[DillPolicy, Tokenizer, ActionStats, dict[str, Any]]:
    """(model in eval mode, tokenizer, action stats, the checkpoint's other entries)."""
    ck = load_checkpoint(path, expect=POLICY_KIND)  # verified, and of the policy kind
    try:
        from dill_cli.models.hf_tokenizer import tokenizer_from_dict

        tokenizer = tokenizer_from_dict(ck["tokenizer"])
        model = build_policy(_checkpoint_policy_config(ck["policy_config"]), tokenizer.vocab_size,
                             getattr(tokenizer, "table", None))
        model.load_state_dict(ck["model"])
        stats = ActionStats.from_dict(ck["action_stats"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise DataError(f"{path}: damaged policy checkpoint ({type(e).__name__}: {str(e).splitlines()[0][:120]})") from None
    model.eval()
    meta = {k: v for k, v in ck.items() if k not in ("model", "tokenizer", "action_stats")}
    return model, tokenizer, stats, meta


class LoadedPolicy:
    """A trained policy as a :class:`~dill_cli.interface.ChunkPolicy`.

    ``predict_chunk`` reads the observation's RGB frame (``camera``, or its only frame),
    tokenises the instruction and returns the (K_a, 7) chunk in raw action units.
    """

    def __init__(self, model: DillPolicy, tokenizer: Tokenizer, stats: ActionStats, meta: dict[str, Any],
                 camera: str | None = None, device: torch.device | str = "cpu"):
        self.device = resolve_device(device)
        self.model, self.tokenizer, self.stats, self.meta = model.to(self.device), tokenizer, stats, meta
        self.camera = camera
        self.resolution = int(meta.get("resolution", 0))
        self.replan_every = int(meta.get("replan_every", 1))
        self.variant = str(meta.get("variant", ""))

    def reset(self) -> None:
        """The policy is stateless between chunks; nothing to forget."""

    def inputs(self, observation: Observation, instruction: str) -> tuple[torch.Tensor, ...]:
        """(images, ids, mask[, proprio]) of one observation, batch of one, on the policy's device:
        the camera pick, image size check, tokenisation and proprioception cut that every
        caller of the model must share (the probes concatenate these rows into batches)."""
        frames = observation.frames
        if self.camera is not None:
            if self.camera not in frames:
                raise DataError(f"observation has no camera {self.camera!r} (has {sorted(frames)})")
            rgb = frames[self.camera].rgb
        elif len(frames) == 1:
            rgb = next(iter(frames.values())).rgb
        else:
            raise DataError(f"observation has {len(frames)} cameras {sorted(frames)}: say which one the policy reads")
        if self.resolution and rgb.shape[:2] != (self.resolution, self.resolution):
            raise DataError(f"the policy was trained on {self.resolution}x{self.resolution} images, "
                            f"got {rgb.shape[1]}x{rgb.shape[0]}")
        images = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None]
        ids, mask = self.tokenizer.encode([instruction])
        inputs = [images, ids, mask]
        p_dim = self.model.cfg.proprio_dim
        if p_dim:
            p = np.asarray(observation.proprio, dtype=np.float32).reshape(-1)
            if len(p) < p_dim:
                raise DataError(f"the policy reads {p_dim} proprioception dims, the observation has {len(p)}")
            inputs.append(torch.from_numpy(p[:p_dim].copy())[None])
        if self.device.type != "cpu":
            inputs = [t.to(self.device) for t in inputs]
        return tuple(inputs)

    @torch.no_grad()
    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        """The (K_a, 7) action chunk for one observation, in raw action units (float32)."""
        chunk = self.model.act(*self.inputs(observation, instruction))[0]
        return np.asarray(self.stats.denormalize(chunk.float().cpu()).numpy(), dtype=np.float32)

    @torch.no_grad()
    def latent(self, observation: Observation, instruction: str) -> np.ndarray:
        """The action-conditioning latent (``[z_look; z_curr]``), for the probes."""
        return self.model(*self.inputs(observation, instruction))["cond"][0].float().cpu().numpy()


def load_policy(path: str | Path, camera: str | None = None, device: torch.device | str = "cpu") -> LoadedPolicy:
    """The policy in ``path`` (a ``policy.pt``) ready for closed-loop use, on ``device``
    (cpu, the default; cuda; or auto = cuda if available). Inference runs in float32."""
    model, tokenizer, stats, meta = read_policy(path)
    return LoadedPolicy(model, tokenizer, stats, meta, camera, device)


def load_controller(path: str | Path, replan_every: int | None = None, camera: str | None = None) -> RecedingHorizon:
    """``reset()`` / ``act(observation, instruction) -> action``: the chunk executed
    ``replan_every`` steps at a time (default: as trained), then re-planned."""
    policy = load_policy(path, camera)
    return RecedingHorizon(policy, replan_every or policy.replan_every)
