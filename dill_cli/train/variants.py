"""The policy variants of the paper's ablation (Appendix B.2, Table 8) and real-world study.

Every variant has the *same* architecture (backbone, Lookahead Predictor, Current
Representation Head, action head on ``[z_look; z_curr]``): they differ only in training
data and loss terms, so costs compare like for like and a single evaluator serves all.

| variant        | SA | lookahead target (L_look)          | L_dis on [z_curr; E_dom(o+)] |
| -------------- | -- | ---------------------------------- | ---------------------------- |
| base           |    | -                                  | -                            |
| base_sa        | x  | -                                  | -                            |
| entangled_la   | x  | entangled encoder, E_ent(o+)       | -                            |
| dill_wo_ch     | x  | E_task(o+)                         | -                            |
| dill_wo_la     | x  | -                                  | x                            |
| dill           | x  | E_task(o+)                         | x                            |
| dill_current   | x  | E_task(current chunk)              | x                            |
| dill_oracle    | x  | the future simulator state (privileged) | x                       |

SA (source augmentation) applies to policy pretraining on the source collection; downstream
tuning uses the split as recorded, with the same loss terms (paper Sec. 3.3: "we fine-tune
the policy with the same lookahead, disentanglement, and action losses").

Choices where the paper leaves room, kept explicit here:

* "w/o CH" and "w/o LA" drop the *objective* of a head, not the head: the paper's text for
  w/o CH says the current representation "is no longer explicitly regularized", and keeping
  every head keeps inference cost identical across variants.
* ``dill_oracle`` is a ceiling, not a method: its lookahead target is view-invariant by
  construction — the simulator state of the future chunk's frames (robot and objects),
  standardised over the split and passed through a fixed random projection
  (:func:`~dill_cli.train.policy_data.state_targets`). It is privileged information that no
  deployed policy has; every table marks it so. It asks whether latent lookahead can cut the
  shortcut at all when its target sees only the task.
* The entangled target encoder is ours (the paper used mean-pooled V-JEPA 2 features, not
  available offline): the same conv video encoder trained on the same source clips with a
  plain time-contrastive InfoNCE and no domain transforms (``dill pretrain-encoder
  --objective entangled``), so nothing asks it to discard view or appearance cues.
"""

from __future__ import annotations

from dataclasses import dataclass

from dill_cli.errors import ConfigError
from dill_cli.names import SPLITS  # downstream splits of the suite that ``dill finetune`` tunes on

__all__ = ["Variant", "VARIANTS", "SPLITS", "get_variant", "check_variant"]


@dataclass(frozen=True)
class Variant:
    """What one variant trains with.

    Attributes:
        name: the params/CLI name.
        source_augmentation: augment the source collection during policy pretraining.
        lookahead: ``None`` (no L_look), ``"task"`` (E_task of the future chunk),
            ``"task_current"`` (E_task of the current chunk), ``"entangled"`` (the
            entangled encoder on the future chunk) or ``"state"`` (the future simulator
            state through a fixed random projection: privileged, the oracle ceiling).
        disentangle: L_dis = SIGReg([z_curr; sg(E_dom(o+))]).
        label: the name in the paper's tables.
    """

    name: str
    source_augmentation: bool
    lookahead: str | None
    disentangle: bool
    label: str

    @property
    def privileged(self) -> bool:
        """Whether the variant trains on information no deployed policy has (the oracle ceiling)."""
        return self.lookahead == "state"

    @property
    def needs_task_domain_encoder(self) -> bool:
        return self.disentangle or self.lookahead in ("task", "task_current")


VARIANTS: dict[str, Variant] = {v.name: v for v in (
    Variant("base", False, None, False, "Base VLA"),
    Variant("base_sa", True, None, False, "Base VLA + SA"),
    Variant("entangled_la", True, "entangled", False, "Entangled LA"),
    Variant("dill_wo_ch", True, "task", False, "DILL w/o CH"),
    Variant("dill_wo_la", True, None, True, "DILL w/o LA"),
    Variant("dill", True, "task", True, "DILL"),
    Variant("dill_current", True, "task_current", True, "DILL-Current"),
    Variant("dill_oracle", True, "state", True, "DILL-Oracle (privileged)"),
)}


def check_variant(name: str) -> str:
    """``name`` if it is a known variant, else a one-line ConfigError."""
    if name not in VARIANTS:
        raise ConfigError(f"unknown variant '{name}' (known: {', '.join(VARIANTS)})")
    return name


def get_variant(name: str) -> Variant:
    """The :class:`Variant` called ``name`` (ConfigError when unknown)."""
    return VARIANTS[check_variant(name)]
