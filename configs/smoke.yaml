# Smoke profile: the smallest run of every stage, for tests (seconds, not minutes).
collect:
  seed: 0
  resolution: 32
  workers: 1
  max_retries: 5
  out_dir: data/smoke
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
