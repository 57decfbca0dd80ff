base: ../params.yaml      # an overlay: params.yaml with the keys below changed (the path is relative to this file)
# dill paper-scale profile: V-JEPA 2 (ViT-L) + LoRA encoders, Qwen2.5-VL + LoRA policy, paper-sized
# heads (Appendix A.4-A.5), for a GPU machine. It holds only the keys that differ from params.yaml; the
# resolved profile has every key of params.yaml (tests check it).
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
  resolution: 256         # V-JEPA 2 vitl-fpc64-256 encodes 256x256 frames
  workers: 16             # one per core; the motion planners and physics run on the CPU
  out_dir: data/paper
  sim_backend: auto       # gpu when CUDA is available: ManiSkill renders with SAPIEN on the GPU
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
  confounded:             # LIBERO-style: 50 demonstrations per task, at the view ranges
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null           # all ten (= evaluate.shortcut.tasks)
  original:
    tasks: null           # every task (LIBERO-Plus perturbs all of a suite's tasks)
  colour_view:            # the paper's real-world protocol: 50 demonstrations per task (App. D)
    episodes_per_task: 50
  suite_probe:            # dill probe --on suite: every protocol task at both training views, never trained on
    episodes_per_task: 20
augment:
  workers: 16
  data_dir: data/paper
  textures: {table: 92, floor: 163, wall: 604, size: 256}   # the paper's pool sizes (procedural here)
  views:
    per_episode: 4
  pairs:
    chunk_len: 8          # T_v: a multiple of V-JEPA 2's tubelet (2)
    task_items: 100000
    domain_items: 100000
    holdout_per_task: 5
pretrain_encoder:
  data_dir: data/paper
  out_dir: data/paper/encoder
  reports_dir: reports/paper/encoder
  entangled_out_dir: data/paper/encoder_entangled
  entangled_reports_dir: reports/paper/encoder_entangled
  steps: 20000
  task_batch: 32          # global (all ranks): 64 task pairs
  domain_batch: 16        # global: 64 domain pairs
  lr: 0.0001              # LoRA adapters and pooling heads only; the ViT-L stays frozen
  warmup_steps: 1000
  sigreg_directions: 256
  checkpoint_every: 500
  threads: 4              # CPU threads per process (data preparation)
  model:
    backbone: vjepa2      # frozen V-JEPA 2 ViT-L, one LoRA adapter per branch
    d_z: 4096
    num_queries: 8
    num_heads: 16
probe:
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  reports_dir: reports/paper/probe
  threads: 4
  policy: data/paper/policy/dill/confounded/policy.pt
  final:
    scenes: 40
policy:
  backbone: qwen2_5_vl    # Qwen2.5-VL with LoRA on its language model; the vision tower stays frozen
  max_text_len: 64        # Qwen tokens per instruction
  proprio_dim: 8
  text_encoder: ""        # small backbone only (Qwen2.5-VL reads the instruction itself)
  d_z: 4096               # = pretrain_encoder.model.d_z
  num_queries: 8
  num_heads: 16
  action_hidden: 2048
  action_bins: 0          # the paper's L1-regression head
  chunk: 50               # K_a
  qwen_dtype: bfloat16
pretrain_policy:
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  entangled_encoder: data/paper/encoder_entangled/encoder.pt
  out_dir: data/paper/policy
  reports_dir: reports/paper/policy
  steps: 30000
  lr: 0.0001
  warmup_steps: 1000
  sigreg_directions: 256
  dis_estimator: sigreg   # the paper's L_dis (the CPU study uses cross_correlation: study log)
  replan_every: 25        # half of a 50-action chunk executed before re-planning
  shift: 0                # random shift: off at paper scale
  checkpoint_every: 1000
  threads: 4
finetune:
  data_dir: data/paper
  encoder: data/paper/encoder/encoder.pt
  entangled_encoder: data/paper/encoder_entangled/encoder.pt
  out_dir: data/paper/policy
  reports_dir: reports/paper/policy
  init: pretrain
  steps: 20000
  per_split:              # every split alike at paper scale (params.yaml tunes the confounded split otherwise)
    original: {steps: 20000}
    colour_view: {steps: 20000}
  lr: 0.0001
  warmup_steps: 500
  sigreg_directions: 256
  dis_estimator: sigreg   # the paper's L_dis (the CPU study uses cross_correlation: study log)
  replan_every: 25
  checkpoint_every: 1000
  threads: 4
  ema: 0.0                # decay of a moving average of the weights, which policy.pt then holds (0: off)
study:
  variants: [base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current]
  robustness_variants: [base, base_sa, dill]
  colour_view_variants: [base, dill, dill_current]
  pretrain_variants: [base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current]
  pipeline_variants: [base_sa, dill_wo_ch, dill_wo_la, dill]
  probe_variants: [base, dill]
  seed_variants: [base, dill]
evaluate:
  workers: 16
  resolution: 256
  reports_dir: reports/paper/eval
  video_scale: 2
  shortcut:
    left_range: [10, 25]
    right_range: [55, 70]
    tasks: null
  robustness:
    episodes_per_condition: 50
    original_episodes: null
    tasks: null
    bg: {texture_size: 256}
report:
  reports_dir: reports/paper   # collect/ and augment/ metrics are written to reports/ whatever the profile
  out: reports/paper/results.md
  figures_dir: reports/paper/figures
  final_probe_variants: [base, dill]
