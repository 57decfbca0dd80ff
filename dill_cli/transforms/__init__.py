"""Domain transformations ``T_eta`` for positive pair mining (paper Appendix A.1, Table 5).

A domain condition ``eta`` (:class:`DomainCondition`) lists one or several transforms with
their sampled parameters and seeds; :func:`apply` renders a :class:`Chunk` under it, purely and
identically on every frame. Four families: viewpoint, environment appearance, camera
heterogeneity and visual degradation (see :data:`FAMILIES`).

This package is a leaf library: it imports only the bottom modules of ``dill_cli`` (errors,
atomic, ...) and itself, never the episode store, the simulators or the params. Beside the
transforms it holds the pure pieces of pair mining (:mod:`~dill_cli.transforms.pairs`: windows,
the held-out split, batching) and the augment preview (:mod:`~dill_cli.transforms.preview`).
Their users (not imported here): the ``dill augment`` stage (:mod:`dill_cli.data.augment`) and
the pair manifest it mines and materialises from the episode stores (:mod:`dill_cli.data.pairs`).
"""

from dill_cli.transforms.chunk import Chunk
from dill_cli.transforms.eta import FAMILY_ORDER, DomainCondition, TransformSpec
from dill_cli.transforms.registry import (FAMILIES, REGISTRY, SEEDED_TYPES, TRANSFORM_TYPES, VIEW_TYPES, apply,
                                          check_types, family_of, sample_condition, sample_type_condition,
                                          transform_def)
from dill_cli.transforms.textures import DEFAULT_COUNTS, TexturePool

__all__ = [
    "Chunk", "DomainCondition", "TransformSpec", "FAMILY_ORDER", "FAMILIES", "TRANSFORM_TYPES", "SEEDED_TYPES",
    "VIEW_TYPES", "REGISTRY", "apply", "check_types", "family_of", "sample_condition", "sample_type_condition",
    "transform_def", "TexturePool", "DEFAULT_COUNTS",
]
