# dill paper-scale profile: V-JEPA 2 (ViT-L) + LoRA encoders, Qwen2.5-VL + LoRA policy, paper-sized
# heads (Appendix A.4-A.5), for a GPU machine. Every key of params.yaml is set here (tests check it).
#
#   dill collect --params configs/paper.yaml
#   dill augment --params configs/paper.yaml
#   torchrun --nproc-per-node=8 -m dill_cli.cli pretrain-encoder --params configs/paper.yaml
#   torchrun --nproc-per-node=8 -m dill_cli.cli pretrain-policy --variant dill --params configs/paper.yaml
#   torchrun --nproc-per-node=8 -m dill_cli.cli finetune --variant dill --split confounded --params configs/paper.yaml
#
# From the paper: the architecture (D_z 4096, 8 queries, 16 heads, two-layer attentive poolers, action
# head hidden 2048 with two residual blocks, K_a 50), V-JEPA 2 / Qwen2.5-VL with LoRA, the texture pool
# sizes (92 / 163 / 604). The paper gives no batch sizes, steps, learning rates, clip length or
# LoRA ranks: those below are our choices for 8 x 80 GB GPUs, NOT measured (docs/scaling.md). Global
# batches are divisible by 1, 2, 4 and 8 processes. Needs the paper extra (transformers + peft) and the
# weights in the Hugging Face cache (local_files_only: true; download them once beforehand).
collect:
  seed: 0
  resolution: 256         # V-JEPA 2 vitl-fpc64-256 encodes 256x256 frames
  workers: 16             # one per core; the motion planners and physics run on the CPU
  max_retries: 5
  out_dir: data/paper
  sim_backend: auto       # gpu when CUDA is available: ManiSkill renders with SAPIEN on the GPU
  suite: spatial
  source:
    tasks:
      - maniskill/PickCube-v1
      - maniskill/PushCube-v1
      - maniskill/PullCube-v1
      - maniskill/StackCube-v1
      - maniskill/LiftPegUpright-v1
      - maniskill/PlaceSphere-v1
      - robosuite/Lift
      - robosuite/Stack
    episodes_per_task: 250
    azimuths: [0, 15, 30, 45, 60, 75, 90]
    elevation: null
  confounded:             # LIBERO-style: 50 demonstrations per task
    episodes_per_task: 50
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null           # all ten (= evaluate.shortcut.tasks)
  original:
    episodes_per_task: 50
    azimuth: 40
    tasks: null           # every task (LIBERO-Plus perturbs all of a suite's tasks)
  colour_view:            # the paper's real-world protocol: 50 demonstrations per task (App. D)
    episodes_per_task: 50
    left_range: [10, 25]
    right_range: [55, 70]
  suite_probe:            # dill probe --on suite: every protocol task at both training views, never trained on
    episodes_per_task: 20
augment:
  seed: 0
  workers: 16
  data_dir: data/paper
  textures: {table: 92, floor: 163, wall: 604, size: 256}   # the paper's pool sizes (procedural here)
  views:
    per_episode: 4
    azimuth_range: [-20, 110]
    elevation_jitter: 10
    distance_scale: [0.85, 1.15]
    roll_range: [-8, 8]
  pairs:
    chunk_len: 8          # T_v: a multiple of V-JEPA 2's tubelet (2)
    frame_stride: 2
    task_items: 100000
    domain_items: 100000
    cross_task_prob: 0.5
    max_parts: 2
    holdout_per_task: 5
    transforms: null
pretrain_encoder:
  seed: 0
  data_dir: data/paper
  out_dir: data/paper/encoder
  reports_dir: reports/paper/encoder
  entangled_out_dir: data/paper/encoder_entangled
  entangled_reports_dir: reports/paper/encoder_entangled
  steps: 20000
  task_batch: 32          # global (all ranks): 64 task pairs
  domain_batch: 16        # global: 64 domain pairs
  lr: 0.0001              # LoRA adapters and pooling heads only; the ViT-L stays frozen
  weight_decay: 0.05
  warmup_steps: 1000
  tau: 0.1
  l_task: 1.0
  l_dom: 1.0
  l_dis: 0.5
  sigreg_directions: 256
  sigreg_sigma: 1.0
  checkpoint_every: 500
  threads: 4              # CPU threads per process (data preparation)
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.0                # decay of a moving average of the weights, which encoder.pt then holds (0: off)
  model:
    backbone: vjepa2      # frozen V-JEPA 2 ViT-L, one LoRA adapter per branch
    d_z: 4096
    num_queries: 8
    num_heads: 16
    channels: 32          # conv backbone only (unused here)
    tubelet: 2            # conv backbone only (unused here)
    vjepa_model: facebook/vjepa2-vitl-fpc64-256
    local_files_only: true
    lora_rank: 16
    lora_alpha: 32.0
probe:
  seed: 1000
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  reports_dir: reports/paper/probe
  clips_per_episode: 2
  conditions: 8
  threads: 4
  policy: data/paper/policy/dill/confounded/policy.pt
  final:
    suite: spatial
    scenes: 40
    expert_steps: [0, 10]
    batch: 64
    conditions: 8
    azimuth_range: [10, 70]
    severity_range: [0.33, 1.0]
    texture_seed: 4241
    image_types: null
    view_bins: [10, 25, 40, 55, 70]
    views_per_bin: 2
    nominal_azimuth: 40
    lights: [nominal, dim, bright_warm, side_cool]
    noises: [clean, sensor_noise, gaussian_blur, motion_blur]
    probe_cs: [0.01, 0.1, 1, 10, 100]
  suite:                  # --on suite: task or view? (collect's suite_probe split)
    every: 3
    batch: 64
    probe_cs: [0.01, 0.1, 1, 10, 100]
policy:
  backbone: qwen2_5_vl    # Qwen2.5-VL with LoRA on its language model; the vision tower stays frozen
  d_model: 64             # small backbone only (unused here)
  channels: 32            # small backbone only
  backbone_layers: 2      # small backbone only
  backbone_heads: 4       # small backbone only
  max_text_len: 64        # Qwen tokens per instruction
  proprio_dim: 8
  keypoints: 0            # small backbone only (Qwen2.5-VL grounds objects itself)
  text_encoder: ""        # small backbone only (Qwen2.5-VL reads the instruction itself)
  d_z: 4096               # = pretrain_encoder.model.d_z
  num_queries: 8
  num_heads: 16
  head_layers: 2
  action_hidden: 2048
  action_blocks: 2
  action_bins: 0          # the paper's L1-regression head
  action_range: 3.0
  chunk: 50               # K_a
  image_stride: 8         # small backbone only (the paper backbone is Qwen2.5-VL)
  qwen_model: Qwen/Qwen2.5-VL-3B-Instruct   # weights and tokenizer
  qwen_config: null
  qwen_image_size: 224    # a multiple of patch 14 x merge 2
  qwen_dtype: bfloat16
  local_files_only: true
  lora_rank: 16
  lora_alpha: 32.0
pretrain_policy:
  seed: 0
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  entangled_encoder: data/paper/encoder_entangled/encoder.pt
  out_dir: data/paper/policy
  reports_dir: reports/paper/policy
  steps: 30000
  batch: 64               # global
  lr: 0.0001
  weight_decay: 0.01
  warmup_steps: 1000
  l_act: 1.0
  l_look: 0.5
  l_dis: 0.5
  tau: 0.1
  sigreg_directions: 256
  sigreg_sigma: 1.0
  dis_estimator: sigreg   # the paper's L_dis (the CPU study uses cross_correlation: study log)
  sa_conditions: 3
  sa_max_parts: 2
  sa_transforms: null
  replan_every: 25        # half of a 50-action chunk executed before re-planning
  shift: 0                # random shift: off at paper scale
  l_ground: 0.0           # the grounding auxiliary is for the from-scratch small backbone
  ground_target: instructed
  checkpoint_every: 1000
  threads: 4
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.0                # decay of a moving average of the weights, which policy.pt then holds (0: off)
finetune:
  seed: 0
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  entangled_encoder: data/paper/encoder_entangled/encoder.pt
  out_dir: data/paper/policy
  reports_dir: reports/paper/policy
  init: pretrain
  steps: 20000
  per_split:              # every split alike at paper scale (params.yaml tunes the confounded split otherwise)
    original: {init: pretrain, steps: 20000}
    colour_view: {init: pretrain, steps: 20000}
  batch: 64
  lr: 0.0001
  weight_decay: 0.01
  warmup_steps: 500
  l_act: 1.0
  l_look: 0.5
  l_dis: 0.5
  tau: 0.1
  sigreg_directions: 256
  sigreg_sigma: 1.0
  dis_estimator: sigreg   # the paper's L_dis (the CPU study uses cross_correlation: study log)
  replan_every: 25
  shift: 0                # random shift: off at paper scale
  l_ground: 0.0           # the grounding auxiliary is for the from-scratch small backbone
  ground_target: instructed
  checkpoint_every: 1000
  threads: 4
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.0                # decay of a moving average of the weights, which policy.pt then holds (0: off)
study:
  variants: [base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current]
  robustness_variants: [base, base_sa, dill]
  probe_variants: [base, dill]
  colour_view_variants: [base, dill, dill_current]
  pretrain_variants: [base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current]
  seeds: [1, 2]
  seed_variants: [base, dill]
  pipeline_variants: [base_sa, dill_wo_ch, dill_wo_la, dill]
evaluate:
  seed: 0
  suite: spatial
  workers: 16
  resolution: 256
  scripted_replan_every: 1
  reports_dir: reports/paper/eval
  video_fps: 10
  video_scale: 2
  max_steps: {pick: 60, point: 40, place: 80}
  shortcut:
    episodes_per_condition: 50
    left_range: [10, 25]
    right_range: [55, 70]
    center_azimuth: 40
    counter_left: 10
    counter_right: 70
    tasks: null
    conditions: [in_dist, center_ood, counter_ood]
  robustness:
    episodes_per_condition: 50
    original_episodes: null
    nominal_azimuth: 40
    tasks: null
    severities: [0.33, 0.67, 1.0]
    camera: {azimuth: 75, elevation: 10, distance_scale: 2.0, roll: 10}
    light: {intensity: 1.0, colour: 0.5, tilt: 60}
    bg: {regions: [wall, floor, table], texture_seed: 7919, textures_per_region: 100, texture_size: 256}
    noise:
      types: [sensor_noise, gaussian_blur, motion_blur, fog, jpeg]
      iso: [400, 6400]
      blur_sigma: [0.5, 2.0]
      motion_length: [2, 9]
      fog_density: [0.15, 0.6]
      jpeg_quality: [40, 8]
  colour_view:
    episodes_per_condition: 40
    left_range: [10, 25]
    right_range: [55, 70]
    left_azimuth: 10
    right_azimuth: 70
report:
  reports_dir: reports/paper   # collect/ and augment/ metrics are written to reports/ whatever the profile
  out: reports/paper/results.md
  figures_dir: reports/paper/figures
  final_probe_variants: [base, dill]
  final_probe_split: confounded
  study_log: docs/study_log.md
  stamp: null
