# Smoke profile: the smallest run of every stage, for tests (seconds, not minutes).
collect:
  seed: 0
  resolution: 32
  workers: 1
  max_retries: 5
  out_dir: data/smoke
  source:
    tasks: [maniskill/PickCube-v1, robosuite/Lift]
    episodes_per_task: 1
    azimuths: [0, 90]
    elevation: null
  confounded:
    episodes_per_task: 1
    left_range: [10, 25]
    right_range: [55, 70]
  original:
    episodes_per_task: 1
    azimuth: 40
