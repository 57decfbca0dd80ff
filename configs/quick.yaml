# Quick profile: every stage of the DVC pipeline in minutes, for a look at the machinery (make quick).
# Tiny data and models: its report is stamped "not a result". scripts/quick.sh runs it in quick/,
# a scratch copy of the repository, so the study's data/ and reports/ are untouched.
collect:
  seed: 0
  resolution: 32
  workers: 2
  max_retries: 5
  out_dir: data
  sim_backend: cpu
  suite: spatial
  source:
    tasks: [maniskill/PickCube-v1, robosuite/Lift]
    episodes_per_task: 2
    azimuths: [0, 90]
    elevation: null
  confounded:
    episodes_per_task: 2
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null
  original: {episodes_per_task: 1, azimuth: 40}
  colour_view:
    episodes_per_task: 2
    left_range: [10, 25]
    right_range: [55, 70]
  suite_probe: {episodes_per_task: 2}
augment:
  seed: 0
  workers: 2
  data_dir: data
  textures: {table: 10, floor: 10, wall: 10, size: 32}
  views:
    per_episode: 1
    azimuth_range: [-20, 110]
    elevation_jitter: 10
    distance_scale: [0.85, 1.15]
    roll_range: [-8, 8]
  pairs: {chunk_len: 4, frame_stride: 2, task_items: 64, domain_items: 64, cross_task_prob: 0.5, max_parts: 2, holdout_per_task: 1,
    transforms: null}
pretrain_encoder:
  seed: 0
  data_dir: data
  out_dir: data/encoder
  reports_dir: reports/encoder
  steps: 20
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
  checkpoint_every: 10
  threads: 2
  grad_clip: 0.0
  ema: 0.0
  model: {backbone: conv, d_z: 32, num_queries: 2, num_heads: 2, channels: 8, tubelet: 2, vjepa_model: facebook/vjepa2-vitl-fpc64-256,
    local_files_only: true, lora_rank: 16, lora_alpha: 32.0}
probe:
  seed: 1000
  data_dir: data
  encoder: data/encoder/encoder.pt
  reports_dir: reports/probe
  clips_per_episode: 2
  conditions: 3
  threads: 2
  policy: data/policy/dill/confounded/policy.pt
  final:
    suite: spatial
    scenes: 4
    expert_steps: [0]
    batch: 64
    conditions: 2
    azimuth_range: [10, 70]
    severity_range: [0.33, 1.0]
    texture_seed: 4241
    image_types: null
    view_bins: [10, 40, 70]
    views_per_bin: 1
    nominal_azimuth: 40
    lights: [nominal, dim]
    noises: [clean, gaussian_blur]
    probe_cs: [0.01, 0.1, 1, 10, 100]
policy: {backbone: small, d_model: 32, channels: 16, backbone_layers: 1, backbone_heads: 2, max_text_len: 32, proprio_dim: 8,
  keypoints: 4, text_encoder: "", d_z: 32, num_queries: 2, num_heads: 2, head_layers: 2, action_hidden: 64, action_blocks: 1, action_bins: 0,
  action_range: 3.0, chunk: 8}
pretrain_policy: {seed: 0, data_dir: data, encoder: data/encoder/encoder.pt, entangled_encoder: data/encoder_entangled/encoder.pt,
  out_dir: data/policy, reports_dir: reports/policy, steps: 20, batch: 16, lr: 0.0003, weight_decay: 0.01, warmup_steps: 2,
  l_act: 1.0, l_look: 0.5, l_dis: 0.5, tau: 0.1, sigreg_directions: 16, sigreg_sigma: 1.0, dis_estimator: sigreg, sa_conditions: 3, sa_max_parts: 2,
  sa_transforms: null, replan_every: 4, shift: 4, l_ground: 2.0, ground_target: instructed, checkpoint_every: 10,
  threads: 2, grad_clip: 0.0, ema: 0.0}
finetune: {seed: 0, data_dir: data, encoder: data/encoder/encoder.pt, entangled_encoder: data/encoder_entangled/encoder.pt,
  out_dir: data/policy, reports_dir: reports/policy, init: pretrain, steps: 20, batch: 16, lr: 0.0003, weight_decay: 0.01,
  warmup_steps: 2, l_act: 1.0, l_look: 0.5, l_dis: 0.5, tau: 0.1, sigreg_directions: 16, sigreg_sigma: 1.0, dis_estimator: sigreg, replan_every: 4,
  shift: 4, l_ground: 2.0, ground_target: instructed, checkpoint_every: 10, threads: 2, grad_clip: 0.0, ema: 0.0}
study:
  variants: [base, dill]
  robustness_variants: [base_sa, dill]
  probe_variants: [dill]
  colour_view_variants: [dill, dill_current]
  pretrain_variants: [base, base_sa, dill, dill_current]
  seeds: [1]
  seed_variants: [base, dill]
  pipeline_variants: [base_sa, dill]
evaluate:
  seed: 0
  suite: spatial
  workers: 2
  resolution: 64
  scripted_replan_every: 1
  reports_dir: reports/eval
  video_fps: 10
  video_scale: 4
  max_steps: {pick: 60, point: 40, place: 80}
  shortcut:
    episodes_per_condition: 2
    left_range: [10, 25]
    right_range: [55, 70]
    center_azimuth: 40
    counter_left: 10
    counter_right: 70
    tasks: null
    conditions: [in_dist, center_ood, counter_ood]
  robustness:
    episodes_per_condition: 1
    original_episodes: null
    nominal_azimuth: 40
    severities: [1.0]
    camera: {azimuth: 75, elevation: 10, distance_scale: 2.0, roll: 10}
    light: {intensity: 1.0, colour: 0.5, tilt: 60}
    bg:
      regions: [wall, floor, table]
      texture_seed: 7919
      textures_per_region: 10
      texture_size: 32
    noise:
      types: [sensor_noise, gaussian_blur, motion_blur, fog, jpeg]
      iso: [400, 6400]
      blur_sigma: [0.5, 2.0]
      motion_length: [2, 9]
      fog_density: [0.15, 0.6]
      jpeg_quality: [40, 8]
  colour_view:
    episodes_per_condition: 2
    left_range: [10, 25]
    right_range: [55, 70]
    left_azimuth: 10
    right_azimuth: 70
report: {reports_dir: reports, out: reports/results.md, figures_dir: reports/figures, final_probe_variants: null,
  final_probe_split: confounded, study_log: docs/study_log.md, stamp: 'Quick profile (configs/quick.yaml): not a
    result. Tiny data and models, a look at the machinery only.'}
