base: ../params.yaml      # an overlay: params.yaml with the keys below changed (the path is relative to this file)
# Smoke profile: the smallest run of every stage, for tests (seconds, not minutes): the colour suite, all ten
# tasks at the view ranges, tiny data and models. It holds only the keys that differ from params.yaml.
collect:
  resolution: 32
  workers: 1
  out_dir: data/smoke
  suite: colour
  source:
    tasks: [maniskill/PickCube-v1, robosuite/Lift]
    episodes_per_task: 2
    azimuths: [0, 90]
  confounded:
    episodes_per_task: 1
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null
  original:
    episodes_per_task: 1
    tasks: null
  colour_view: {episodes_per_task: 1}
  suite_probe: {episodes_per_task: 2}
augment:
  workers: 1
  data_dir: data/smoke
  textures: {table: 10, floor: 10, wall: 10, size: 32}
  pairs: {frame_stride: 1, task_items: 32, domain_items: 32}
pretrain_encoder:
  data_dir: data/smoke
  out_dir: data/smoke/encoder
  steps: 6
  task_batch: 4
  domain_batch: 2
  warmup_steps: 2
  sigreg_directions: 16
  checkpoint_every: 2
  threads: 1
  model: {d_z: 16, num_queries: 2, num_heads: 2, channels: 8}
probe:
  data_dir: data/smoke
  encoder: data/smoke/encoder/encoder.pt
  conditions: 3
  threads: 1
  policy: data/smoke/policy/dill/confounded/policy.pt
  final: {suite: colour, scenes: 4, expert_steps: [0], batch: 32, conditions: 2, view_bins: [10, 40, 70], views_per_bin: 1,
          lights: [nominal, dim], noises: [clean, gaussian_blur]}
evaluate:
  suite: colour
  workers: 1
  video_scale: 2
  shortcut: {episodes_per_condition: 2, left_range: [10, 25], right_range: [55, 70], tasks: null}
  robustness:
    episodes_per_condition: 2
    original_episodes: null
    tasks: null
    severities: [1.0]
    bg: {textures_per_region: 10, texture_size: 64}
  colour_view: {episodes_per_condition: 4}
policy: {d_model: 16, channels: 8, backbone_layers: 1, backbone_heads: 2, max_text_len: 16, proprio_dim: 8, keypoints: 4,
         text_encoder: "", d_z: 16, num_queries: 2, num_heads: 2, action_hidden: 32, action_blocks: 1, action_bins: 0, chunk: 4}
pretrain_policy:
  <<: &policy_train       # the fields finetune shares (finetune: <<: *policy_train)
    data_dir: data/smoke
    encoder: data/smoke/encoder/encoder.pt
    entangled_encoder: data/smoke/encoder_entangled/encoder.pt
    out_dir: data/smoke/policy
    steps: 4
    batch: 8
    lr: 0.001
    warmup_steps: 1
    sigreg_directions: 16
    dis_estimator: sigreg
    replan_every: 2
    shift: 2
    l_ground: 1.0
    checkpoint_every: 2
    threads: 1
  sa_conditions: 1
  sa_max_parts: 1
finetune:
  <<: *policy_train
  init: pretrain
  per_split: !replace {}  # every split alike (params.yaml's per-split keys dropped)
  ema: 0.0
study:
  variants: [base, dill]
  seed_variants: [base, dill]
  robustness_variants: [dill]
  probe_variants: [dill]
  colour_view_variants: [dill]
  pretrain_variants: null
  pipeline_variants: []
