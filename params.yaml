# dill default profile: the study of the shortcut protocol configuration (docs/study_log.md, rung 10: spatial suite,
# tasks 0 and 4, fixed views 10 / 70, 50 demos per task, categorical head, no proprioception, frozen sentence
# encoder, moving-average weights, no random shift, 6000 tuning steps): `base` from scratch and the paper's
# pipeline pair `base_sa_pretrained` / `dill_pretrained` (pretrained on the source collection, then tuned), each over
# three training seeds, and the robustness pair on tasks 0 and 4 at the nominal view (3000 steps from its
# pretraining), sized for 2 h on a 2-core CPU (docs/study_log.md, "The default run's budget"). The from-scratch
# `dill` rows, the ablation rows and the colour-view protocol are presets (README, "Results"):
#   dvc exp run -S 'study.variants=[base,dill]' -S 'study.seed_variants=[base,dill]' -S 'study.probe_variants=[base,dill]'
#   dvc exp run -S 'study.variants=[base,base_sa,entangled_la,dill_wo_ch,dill_wo_la,dill]' ...
# Every stage reads only its section. Override any key on the command line: dill collect --set collect.resolution=32
collect:
  seed: 0
  resolution: 64          # square images, pixels
  workers: 2              # worker processes (one per core)
  max_retries: 5          # failed expert episodes are retried with a new seed, never stored
  out_dir: data
  sim_backend: cpu        # cpu | gpu | auto (gpu if CUDA): ManiSkill rendering, see docs/scaling.md
  suite: spatial          # benchmark suite of the confounded and original splits: spatial | colour (docs/suites.md)
  source:                 # multi-view source collection for encoder/policy pretraining
    tasks:
      - maniskill/PickCube-v1
      - maniskill/PushCube-v1
      - maniskill/LiftPegUpright-v1
      - maniskill/PullCube-v1
      - robosuite/Lift
      - robosuite/Stack
    episodes_per_task: 4   # 8 doubles collect and augment (544 s vs ~270 s)
    azimuths: [0, 30, 60, 90]   # one camera per azimuth, every episode rendered by all
    elevation: null             # null: the scene's default
  confounded:             # shortcut split: Task-L only at left views, Task-R only at right views
    episodes_per_task: 50   # Xing's 50 demos per task (20-40 gave less competent policies: docs/study_log.md)
    left_range: [10, 10]    # fixed views: the protocol configuration (ranges [10, 25] / [55, 70]: not competent)
    right_range: [70, 70]
    tasks: [0, 4]         # suite task ids collected (null: all ten); [0, 4]: Xing's one task per group (= evaluate.shortcut.tasks)
  original:               # robustness split: the suite's tasks at one nominal view
    episodes_per_task: 50   # Xing's 50, as the confounded split (ten tasks x 20 demos: 10 % Original, study log)
    azimuth: 40
    tasks: [0, 4]         # suite task ids collected (null: all ten); = evaluate.robustness.tasks
  colour_view:            # paper's real-world protocol (Sec. 4.4): always the colour suite, whatever suite says
    episodes_per_task: 20   # x4 tasks: pick_red, point_red (left views only), pick_blue, point_blue (right only)
    left_range: [10, 25]    # red targets' views
    right_range: [55, 70]   # blue targets' views
  suite_probe:            # dill probe --on suite: confounded.tasks, each episode seen by a left and a right camera
    episodes_per_task: 8    # held-out initial states; never trained on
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
    task_view_prob: 0.0   # beyond the paper: share of task pairs whose positive is another camera
    holdout_per_task: 1
    transforms: null      # null: every transform type
pretrain_encoder:         # Task-Domain Encoder, L_TDD (paper Eq. 6)
  seed: 0
  data_dir: data
  out_dir: data/encoder
  reports_dir: reports/encoder
  steps: 300             # 600 in the long recipe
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
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.0                # decay of a moving average of the weights, which encoder.pt then holds (0: off)
  dis_estimator: sigreg   # L_dis: sigreg (paper) | cross_correlation (beyond the paper: z_task vs z_dom directly)
  task_positives: clip    # L_task's positives: clip (paper) | episode | task (beyond the paper: every clip of the pair's episode / task)
  l_view: 0.0             # weight of L_view, the per-camera term on z_task (beyond the paper; needs task_positives episode|task; 0: off)
  l_action: 0.0           # weight of L_action, a read-out of each clip's actions from z_task (beyond the paper; 0: off)
  artifact_dir: ""        # publish the trained encoder.pt with its provenance.json here ("": no)
  frozen: ""              # install this published encoder artifact (checked against its provenance) instead of training ("": train)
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
  policy: data/policy/dill/confounded/policy.pt   # --repr final's default --policy
  final:                  # --repr final: the policy's action-conditioning latent on held-out suite scenes (~1 min)
    suite: spatial        # = collect.suite (the suite the probed policies were tuned on)
    scenes: 20            # fresh layout seeds; Task-L and Task-R tasks alternately
    expert_steps: [0, 10] # observations after this many scripted-expert steps (0: reset state)
    batch: 64
    conditions: 8         # similarity: camera + lights + background (simulator) + one image transform each
    azimuth_range: [10, 70]
    severity_range: [0.33, 1.0]
    texture_seed: 4241    # background textures unseen in training and evaluation
    image_types: null     # null: every transform type not done in the simulator
    view_bins: [10, 25, 40, 55, 70]   # viewpoint probe: azimuth bins
    views_per_bin: 2
    nominal_azimuth: 40   # camera of the lighting and noise probes
    lights: [nominal, dim, bright_warm, side_cool]        # of nominal, dim, bright_warm, side_cool, red_tint
    noises: [clean, sensor_noise, gaussian_blur, motion_blur]  # of clean, sensor_noise, gaussian_blur, motion_blur, fog, jpeg
    probe_cs: [0.01, 0.1, 1, 10, 100]  # logistic regression inverse L2 strengths, chosen by 3-fold CV
  suite:                  # --on suite: task or view? the latents on collect's suite_probe split (~1 min)
    every: 3              # every 3rd step of each episode and camera
    batch: 64
    probe_cs: [0.01, 0.1, 1, 10, 100]
policy:                   # architecture shared by every variant (paper scale: configs/paper.yaml)
  backbone: small         # small (CNN + token transformer, from scratch) | qwen2_5_vl (LoRA, paper extra)
  d_model: 64
  channels: 32
  backbone_layers: 2
  backbone_heads: 4
  max_text_len: 32
  proprio_dim: 0          # 8: end-effector position + quaternion + gripper opening; 0: images and words only (protocol configuration)
  keypoints: 0            # instruction-conditioned spatial-softmax keypoint tokens (stride-2 map; the colour suite used 16); 0: none
  text_encoder: minilm    # "": learned word embeddings; minilm: frozen all-MiniLM-L6-v2 sentence embedding (its wheel)
  d_z: 128                # = pretrain_encoder.model.d_z
  num_queries: 4
  num_heads: 4
  head_layers: 2
  action_hidden: 256
  action_blocks: 2
  action_bins: 64         # 0: L1-regression head (paper; freezes at swapped views); B >= 2: multimodal categorical head, B values per action dim
  action_range: 3.0       # its values span [-3, 3] normalised units (action std)
  chunk: 8                # K_a, actions per predicted chunk
  image_stride: 8         # pixels a side per image token (12: a 96 px image in the 8 x 8 tokens of a 64 px one)
pretrain_policy:          # L_policy on the multi-view source collection
  seed: 0
  data_dir: data
  encoder: data/encoder/encoder.pt
  entangled_encoder: data/encoder_entangled/encoder.pt
  out_dir: data/policy
  reports_dir: reports/policy
  steps: 1000            # item 5's curve: the smallest budget within 5 points of each robustness variant's best (study log)
  batch: 64
  lr: 0.0003              # 1e-3 stalls: the policy could not even overfit 200 samples (L_act ~3 after 400 steps)
  weight_decay: 0.01
  warmup_steps: 30
  l_act: 1.0
  l_look: 0.5
  l_dis: 0.5
  tau: 0.1
  sigreg_directions: 64    # M random directions per step (resampled every step)
  sigreg_sigma: 1.0
  dis_estimator: cross_correlation  # L_dis: sigreg (the paper's) | cross_correlation (direct; chosen by the suite probe of z_curr, study log)
  sa_conditions: 3        # SA: augmented versions of every sample, besides the plain one
  sa_max_parts: 2
  sa_transforms: null     # null: every transform type
  replan_every: 4
  shift: 4                # random-shift augmentation of o_t, pixels
  l_ground: 0.0           # grounding auxiliary weight (needs policy.keypoints; the colour suite used 2.0)
  ground_target: instructed  # keypoint 0 -> the instructed object's centroid | objects (keypoint j -> object j; 2% in-dist)
  checkpoint_every: 50
  threads: 2
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.0                # decay of a moving average of the weights, which policy.pt then holds (0: off)
finetune:                 # the same objective on a downstream split, from the variant's pretrained policy
  seed: 0
  data_dir: data
  encoder: data/encoder/encoder.pt
  entangled_encoder: data/encoder_entangled/encoder.pt
  out_dir: data/policy
  reports_dir: reports/policy
  init: scratch           # the protocol configuration: tuned from scratch (the 100-step pretrained init froze: study log, test C)
  steps: 6000             # the protocol configuration's
  per_split:              # keys that one split sets otherwise
    original: {init: pretrain, steps: 3000}      # the robustness pair differs by its pretraining; 3000: base_sa 9/10 Original
    colour_view: {init: pretrain, steps: 3000}   # the colour-view preset, as it was run
  batch: 64
  lr: 0.0003              # 1e-3 stalls: the policy could not even overfit 200 samples (L_act ~3 after 400 steps)
  weight_decay: 0.01
  warmup_steps: 30
  l_act: 1.0
  l_look: 0.5
  l_dis: 0.5
  tau: 0.1
  sigreg_directions: 64    # M random directions per step (resampled every step)
  sigreg_sigma: 1.0
  dis_estimator: cross_correlation  # L_dis: sigreg (the paper's) | cross_correlation (direct; chosen by the suite probe of z_curr, study log)
  replan_every: 4
  shift: 0                # random-shift augmentation of o_t, pixels (4 cost the 1 px grasp at the fixed camera: study log, rung 10)
  l_ground: 0.0           # grounding auxiliary weight (needs policy.keypoints; the colour suite used 2.0)
  ground_target: instructed  # keypoint 0 -> the instructed object's centroid | objects (keypoint j -> object j; 2% in-dist)
  checkpoint_every: 50
  threads: 2
  grad_clip: 0.0          # max global gradient norm before each update (0: no clipping)
  ema: 0.999              # decay of a moving average of the weights, which policy.pt then holds (0: off)
study:                    # what dvc repro trains and evaluates
  variants: [base]        # shortcut diagnostic tuned as finetune.init says (from scratch); presets add dill, base_sa, entangled_la, dill_wo_ch, dill_wo_la
  robustness_variants: [base_sa, dill]        # visual robustness (original split; paper Table 1's rows)
  probe_variants: [base]                      # final-latent diagnostics (confounded split); the pipeline rows: probe-suite-pipeline
  colour_view_variants: []   # colour-view protocol (paper Table tab:real_world_main's rows): the preset [base, dill, dill_current]
  # pretrain-policy's list: every variant above (the colour-view preset adds dill_current, tuned only on that split)
  pretrain_variants: [base, base_sa, dill]
  # the headline comparison over training seeds: each seed variant is tuned on the confounded split and
  # evaluated on the shortcut protocol once per seed (finetune.seed = the seed; a pretrained start is the one
  # run's, finetune.start_dir; stages *-seeds, files under data/policy_seeds/s<seed>/ and
  # reports/eval_seeds/<variant>_s<seed>/); every other row of the report is one run. Each seed adds one
  # finetune + evaluate per variant.
  # The one run (finetune.seed 0) is the first seed of the comparison, so these two make three.
  seeds: [1, 2]
  seed_variants: [base]                       # a subset of variants
  # the paper's pipeline (rows <variant>_pretrained, issue 36): pretrained on the source collection with the
  # variant's augmentation (pretrain-policy), then tuned on the confounded split (finetune.init pretrain), over
  # finetune.seed and study.seeds (DVC stages *-pipeline*; files under <variant>_pretrained/). base_sa is the
  # data-matched control: the same pretraining data and steps, the action loss only
  pipeline_variants: [base_sa, dill]
evaluate:                 # closed-loop rollouts in the benchmark suite (dill evaluate)
  seed: 0                 # initial states and perturbations derive from it, never from the policy
  suite: spatial          # = collect.suite: spatial (LIBERO-Spatial-style) | colour (LIBERO-Goal-style)
  workers: 2
  resolution: 64          # scripted policies' images; a trained policy's own resolution wins
  scripted_replan_every: 1
  reports_dir: reports/eval
  video_fps: 10
  video_scale: 4
  max_steps: {pick: 60, point: 40, place: 80}   # control steps (10 Hz) by verb; the experts need ~25 / ~12 / ~45
  shortcut:               # paper Sec. 4.1 / App. B.1; ranges = collect.confounded's
    episodes_per_condition: 50        # x3 conditions (in_dist, center_ood, counter_ood)
    left_range: [10, 10]  # = collect.confounded's fixed views
    right_range: [70, 70]
    center_azimuth: 40
    counter_left: 10      # Task-R evaluated here
    counter_right: 70     # Task-L evaluated here
    tasks: [0, 4]         # commanded task ids, cycled (null: all ten); = collect.confounded.tasks
    conditions: [in_dist, center_ood, counter_ood]   # the conditions run (a subset skips the others)
  robustness:             # paper Sec. 4.2 / App. B.3, LIBERO-Plus style; Noise reuses the SA transforms (not zero-shot)
    episodes_per_condition: 10        # x 4 categories x 3 severities = 120 episodes, + Original's 30 below
    original_episodes: 30  # Original alone (null: episodes_per_condition): 30 for the robustness baseline (issue 36)
    nominal_azimuth: 40   # collect.original.azimuth
    tasks: [0, 4]         # commanded task ids, cycled (null: all ten); = collect.original.tasks
    severities: [0.33, 0.67, 1.0]
    camera: {azimuth: 75, elevation: 10, distance_scale: 2.0, roll: 10}
    light: {intensity: 1.0, colour: 0.5, tilt: 60}
    bg: {regions: [wall, floor, table], texture_seed: 7919, textures_per_region: 100, texture_size: 128}
    noise:
      types: [sensor_noise, gaussian_blur, motion_blur, fog, jpeg]
      iso: [400, 6400]
      blur_sigma: [0.5, 2.0]
      motion_length: [2, 9]
      fog_density: [0.15, 0.6]
      jpeg_quality: [40, 8]
  colour_view:            # paper Sec. 4.4 / App. D, always the colour suite; ranges = collect.colour_view's
    episodes_per_condition: 40        # x2 conditions (in_dist, swapped); tasks cycle pick_red, point_red, pick_blue, point_blue
    left_range: [10, 25]
    right_range: [55, 70]
    left_azimuth: 10      # swapped: blue targets evaluated here
    right_azimuth: 70     # swapped: red targets evaluated here
report:                   # dill report: reports/results.md + reports/figures/*.png, ours beside the paper's numbers
  reports_dir: reports    # the stages' metrics (collect/ augment/ encoder/ probe/ policy/ eval/ costs.json)
  out: reports/results.md
  figures_dir: reports/figures
  final_probe_variants: null          # final-latent probes listed (null: study.probe_variants)
  final_probe_split: confounded       # the split those policies were tuned on
  study_log: docs/study_log.md        # what was tried and what it moved (kept by hand), included verbatim
  stamp: null                         # one line above the report (configs/quick.yaml: "not a result")
