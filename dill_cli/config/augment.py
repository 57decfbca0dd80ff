"""The ``augment`` section: the texture pool, the re-rendered views and the positive-pair mining."""

from __future__ import annotations

from dataclasses import dataclass, field

from dill_cli.config.loader import _require, check_transform_types, params_section


@dataclass
class TextureConfig:
    """The procedural texture pool for background replacement (paper: 92 / 163 / 604)."""

    table: int = 200
    floor: int = 250
    wall: int = 400
    size: int = 64


@dataclass
class ViewsConfig:
    """Extra cameras re-rendered from the stored simulator states of the source collection."""

    per_episode: int = 2
    azimuth_range: list[float] = field(default_factory=lambda: [-20.0, 110.0])
    elevation_jitter: float = 10.0  # degrees around the scene's default elevation
    distance_scale: list[float] = field(default_factory=lambda: [0.85, 1.15])
    roll_range: list[float] = field(default_factory=lambda: [-8.0, 8.0])


@dataclass
class PairsConfig:
    """Pair mining (paper Appendix A.1)."""

    chunk_len: int = 4  # frames per clip (T_v)
    frame_stride: int = 1
    task_items: int = 2048  # manifest size; training cycles through it
    domain_items: int = 2048
    cross_task_prob: float = 0.5  # domain source pairs: cross-task clips of one camera bucket vs same episode
    max_parts: int = 2  # transforms combined in one sampled domain condition
    #: beyond the paper: the share of task-positive pairs whose positive is rendered from another
    #: camera than the anchor's (0: the paper's pairs, where only a drawn rendered_view changes it)
    task_view_prob: float = 0.0
    holdout_per_task: int = 1  # episodes per task kept out of the manifest, for the probes
    #: transform types to sample from (null: all)
    transforms: list[str] | None = None


@params_section("augment")
@dataclass
class AugmentConfig:
    seed: int = 0
    workers: int = 2
    data_dir: str = "data"
    textures: TextureConfig = field(default_factory=TextureConfig)
    views: ViewsConfig = field(default_factory=ViewsConfig)
    pairs: PairsConfig = field(default_factory=PairsConfig)

    def validate(self) -> None:
        _require(self.views.per_episode >= 0, "augment.views.per_episode", "must be >= 0")
        for key in ("azimuth_range", "distance_scale", "roll_range"):
            r = getattr(self.views, key)
            _require(len(r) == 2 and r[0] <= r[1], f"augment.views.{key}", "must be [low, high] with low <= high")
        _require(self.pairs.chunk_len >= 1 and self.pairs.frame_stride >= 1, "augment.pairs.chunk_len", "must be >= 1")
        _require(self.pairs.task_items >= 1 and self.pairs.domain_items >= 1, "augment.pairs", "items must be >= 1")
        _require(0.0 <= self.pairs.cross_task_prob <= 1.0, "augment.pairs.cross_task_prob", "must be in [0, 1]")
        _require(self.pairs.max_parts >= 1, "augment.pairs.max_parts", "must be >= 1")
        _require(0.0 <= self.pairs.task_view_prob <= 1.0, "augment.pairs.task_view_prob", "must be in [0, 1]")
        _require(self.pairs.task_view_prob == 0 or self.pairs.transforms is None
                 or "rendered_view" in self.pairs.transforms, "augment.pairs.task_view_prob",
                 "needs rendered_view among augment.pairs.transforms")
        _require(min(self.textures.table, self.textures.floor, self.textures.wall) >= 1, "augment.textures",
                 "every region needs at least one texture")
        if self.pairs.transforms is not None:
            check_transform_types(self.pairs.transforms)
