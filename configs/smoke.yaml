# Smoke profile: the smallest run of every stage, for tests (seconds, not minutes).
collect:
  seed: 0
  resolution: 32
  workers: 1
  max_retries: 5
  out_dir: data/smoke
  sim_backend: cpu
  source:
    tasks: [maniskill/PickCube-v1, robosuite/Lift]
    episodes_per_task: 2
    azimuths: [0, 90]
    elevation: null
  confounded:
    episodes_per_task: 1
    left_range: [10, 25]
    right_range: [55, 70]
  original:
    episodes_per_task: 1
    azimuth: 40
  colour_view: {episodes_per_task: 1, left_range: [10, 25], right_range: [55, 70]}
  suite_probe: {episodes_per_task: 2}
augment:
  seed: 0
  workers: 1
  data_dir: data/smoke
  textures: {table: 10, floor: 10, wall: 10, size: 32}
  views: {per_episode: 1, azimuth_range: [-20, 110], elevation_jitter: 10, distance_scale: [0.85, 1.15], roll_range: [-8, 8]}
  pairs: {chunk_len: 4, frame_stride: 1, task_items: 32, domain_items: 32, cross_task_prob: 0.5, max_parts: 2, holdout_per_task: 1, transforms: null}
pretrain_encoder:
  seed: 0
  data_dir: data/smoke
  out_dir: data/smoke/encoder
  reports_dir: reports/encoder
  steps: 6
  task_batch: 4
  domain_batch: 2
  lr: 0.001
  weight_decay: 0.05
  warmup_steps: 2
  tau: 0.1
  l_task: 1.0
  l_dom: 1.0
  l_dis: 0.5
  sigreg_directions: 16
  sigreg_sigma: 1.0
  checkpoint_every: 2
  threads: 1
  model: {backbone: conv, d_z: 16, num_queries: 2, num_heads: 2, channels: 8, tubelet: 2}
probe:
  seed: 1000
  data_dir: data/smoke
  encoder: data/smoke/encoder/encoder.pt
  reports_dir: reports/probe
  clips_per_episode: 2
  conditions: 3
  threads: 1
  policy: data/smoke/policy/dill/confounded/policy.pt
  final: {scenes: 4, expert_steps: [0], batch: 32, conditions: 2, view_bins: [10, 40, 70], views_per_bin: 1,
          lights: [nominal, dim], noises: [clean, gaussian_blur]}
evaluate:
  seed: 0
  workers: 1
  resolution: 64
  scripted_replan_every: 1
  reports_dir: reports/eval
  video_fps: 10
  video_scale: 2
  max_steps: {pick: 60, point: 40, place: 80}
  shortcut: {episodes_per_condition: 2, left_range: [10, 25], right_range: [55, 70], center_azimuth: 40, counter_left: 10, counter_right: 70}
  robustness:
    episodes_per_condition: 2
    nominal_azimuth: 40
    severities: [1.0]
    camera: {azimuth: 75, elevation: 10, distance_scale: 2.0, roll: 10}
    light: {intensity: 1.0, colour: 0.5, tilt: 60}
    bg: {regions: [wall, floor, table], texture_seed: 7919, textures_per_region: 10, texture_size: 64}
    noise: {types: [sensor_noise, gaussian_blur, motion_blur, fog, jpeg], iso: [400, 6400], blur_sigma: [0.5, 2.0], motion_length: [2, 9], fog_density: [0.15, 0.6], jpeg_quality: [40, 8]}
  colour_view: {episodes_per_condition: 4, left_range: [10, 25], right_range: [55, 70], left_azimuth: 10, right_azimuth: 70}
policy: {backbone: small, d_model: 16, channels: 8, backbone_layers: 1, backbone_heads: 2, max_text_len: 16, proprio_dim: 8, keypoints: 4, d_z: 16, num_queries: 2, num_heads: 2, head_layers: 2, action_hidden: 32, action_blocks: 1, chunk: 4}
pretrain_policy:
  <<: &policy_train       # the fields finetune shares (finetune: *policy_train)
    seed: 0
    data_dir: data/smoke
    encoder: data/smoke/encoder/encoder.pt
    entangled_encoder: data/smoke/encoder_entangled/encoder.pt
    out_dir: data/smoke/policy
    reports_dir: reports/policy
    init: pretrain
    steps: 4
    batch: 8
    lr: 0.001
    weight_decay: 0.01
    warmup_steps: 1
    l_act: 1.0
    l_look: 0.5
    l_dis: 0.5
    tau: 0.1
    sigreg_directions: 16
    sigreg_sigma: 1.0
    dis_estimator: sigreg  # the loss weights' default before it became params.yaml's cross_correlation
    replan_every: 2
    shift: 2
    l_ground: 1.0
    checkpoint_every: 2
    threads: 1
  sa_conditions: 1
  sa_max_parts: 1
  sa_transforms: null
finetune: *policy_train
study:
  variants: [base, dill]
  robustness_variants: [dill]
  probe_variants: [dill]
  colour_view_variants: [dill]
  pipeline_variants: []
report:
  reports_dir: reports
  out: reports/results.md
  figures_dir: reports/figures
  final_probe_variants: null
  final_probe_split: confounded
