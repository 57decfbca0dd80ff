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
