# dill default profile: the whole study on a 2-core CPU. Every stage reads only its section.
# Override any key on the command line: dill collect --set collect.resolution=32
collect:
  seed: 0
  resolution: 64          # square images, pixels
  workers: 2              # worker processes (one per core)
  max_retries: 5          # failed expert episodes are retried with a new seed, never stored
  out_dir: data
  source:                 # multi-view source collection for encoder/policy pretraining
    tasks:
      - maniskill/PickCube-v1
      - maniskill/PushCube-v1
      - maniskill/LiftPegUpright-v1
      - maniskill/PullCube-v1
      - robosuite/Lift
      - robosuite/Stack
    episodes_per_task: 8
    azimuths: [0, 30, 60, 90]   # one camera per azimuth, every episode rendered by all
    elevation: null             # null: the scene's default
  confounded:             # shortcut split: Task-L only at left views, Task-R only at right views
    episodes_per_task: 10
    left_range: [10, 25]
    right_range: [55, 70]
  original:               # robustness split: all tasks at one nominal view
    episodes_per_task: 10
    azimuth: 40
augment:
  seed: 0
  workers: 2
  data_dir: data
  textures:               # procedural pool for background replacement (paper: 92 / 163 / 604)
    table: 200
    floor: 250
    wall: 400
    size: 64
  views:                  # extra cameras re-rendered from the stored simulator states
    per_episode: 1
    azimuth_range: [-20, 110]
    elevation_jitter: 10
    distance_scale: [0.85, 1.15]
    roll_range: [-8, 8]
  pairs:                  # positive-pair mining, paper Appendix A.1
    chunk_len: 4
    frame_stride: 2
    task_items: 2048
    domain_items: 2048
    cross_task_prob: 0.5
    max_parts: 2
    holdout_per_task: 1
    transforms: null      # null: every transform type
pretrain_encoder:         # Task-Domain Encoder, L_TDD (paper Eq. 6)
  seed: 0
  data_dir: data
  out_dir: data/encoder
  reports_dir: reports/encoder
  steps: 600
  task_batch: 16          # items of 2 task pairs -> 32 pairs
  domain_batch: 8         # items of 4 domain pairs -> 32 pairs
  lr: 0.001
  weight_decay: 0.05
  warmup_steps: 50
  tau: 0.1
  l_task: 1.0
  l_dom: 1.0
  l_dis: 0.5
  sigreg_directions: 128
  sigreg_sigma: 1.0
  checkpoint_every: 25
  threads: 2
  model:
    backbone: conv        # conv (from scratch, CPU) | vjepa2 (frozen V-JEPA 2 + LoRA, needs the paper extra)
    d_z: 128
    num_queries: 4
    num_heads: 4
    channels: 32
    tubelet: 2
    vjepa_model: facebook/vjepa2-vitl-fpc64-256
    local_files_only: true
    lora_rank: 16
    lora_alpha: 32.0
probe:                    # similarity diagnostics on unseen task-domain pairs
  seed: 1000
  data_dir: data
  encoder: data/encoder/encoder.pt
  reports_dir: reports/probe
  clips_per_episode: 2
  conditions: 8
  threads: 2
