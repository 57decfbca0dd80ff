base: ../params.yaml      # an overlay: params.yaml with the keys below changed (the path is relative to this file)
# Quick profile: every stage of the DVC pipeline in minutes, for a look at the machinery (make quick).
# Tiny data and models: its report is stamped "not a result". scripts/quick.sh runs it in quick/,
# a scratch copy of the repository, so the study's data/ and reports/ are untouched.
collect:
  resolution: 32
  source:
    tasks: [maniskill/PickCube-v1, robosuite/Lift]
    episodes_per_task: 2
    azimuths: [0, 90]
  confounded:
    episodes_per_task: 2
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null
  original: {episodes_per_task: 1, tasks: null}
  colour_view: {episodes_per_task: 2}
  suite_probe: {episodes_per_task: 2}
augment:
  textures: {table: 10, floor: 10, wall: 10, size: 32}
  pairs: {task_items: 64, domain_items: 64}
pretrain_encoder:
  steps: 20
  task_batch: 4
  domain_batch: 2
  warmup_steps: 2
  sigreg_directions: 16
  checkpoint_every: 10
  model: {d_z: 32, num_queries: 2, num_heads: 2, channels: 8}
probe:
  conditions: 3
  final:
    scenes: 4
    expert_steps: [0]
    conditions: 2
    view_bins: [10, 40, 70]
    views_per_bin: 1
    lights: [nominal, dim]
    noises: [clean, gaussian_blur]
policy: {d_model: 32, channels: 16, backbone_layers: 1, backbone_heads: 2, proprio_dim: 8, keypoints: 4, text_encoder: "",
  d_z: 32, num_queries: 2, num_heads: 2, action_hidden: 64, action_blocks: 1, action_bins: 0}
pretrain_policy: {steps: 20, batch: 16, warmup_steps: 2, sigreg_directions: 16, dis_estimator: sigreg, l_ground: 2.0,
  checkpoint_every: 10}
finetune: {init: pretrain, steps: 20, per_split: !replace {}, batch: 16, warmup_steps: 2, sigreg_directions: 16,
  dis_estimator: sigreg, shift: 4, l_ground: 2.0, checkpoint_every: 10, ema: 0.0}
study:
  variants: [base, dill]
  probe_variants: [dill]
  colour_view_variants: [dill, dill_current]
  pretrain_variants: [base, base_sa, dill, dill_current]
  seeds: [1]
  seed_variants: [base, dill]
evaluate:
  shortcut:
    episodes_per_condition: 2
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null
  robustness:
    episodes_per_condition: 1
    original_episodes: null
    severities: [1.0]
    bg: {textures_per_region: 10, texture_size: 32}
    tasks: null
  colour_view: {episodes_per_condition: 2}
report: {stamp: 'Quick profile (configs/quick.yaml): not a result. Tiny data and models, a look at the machinery only.'}
