"""Closed-loop evaluation in the benchmark suite (``dill evaluate``).

* :mod:`~dill_cli.eval.protocols` — the three protocols (shortcut, robustness, colour-view) as fixed episode plans: conditions,
  seeds, tasks, cameras and perturbations, none of which depend on the policy;
* :mod:`~dill_cli.eval.perturbations` — the robustness categories' draws (Camera, Light, BG,
  Noise) at a severity;
* :mod:`~dill_cli.eval.spec` — a ``--policy`` as a picklable spec that every worker rebuilds;
* :mod:`~dill_cli.eval.policies` — what ``--policy`` names: a trained checkpoint, the expert or
  the view-follower, turned into a step-by-step controller;
* :mod:`~dill_cli.eval.external` — ``ws://`` policy servers and ``py:`` plug-ins;
* :mod:`~dill_cli.eval.calibration` — the view-follower, a deliberately shortcut-following
  scripted policy that calibrates the shortcut metric;
* :mod:`~dill_cli.eval.rollout` — one episode in a worker process;
* :mod:`~dill_cli.eval.metrics` and :mod:`~dill_cli.eval.stats` — rates with Wilson intervals,
  shortcut degree, per-task breakdowns, category drops;
* :mod:`~dill_cli.eval.videos` — MP4s and contact sheets;
* :mod:`~dill_cli.eval.evaluate` — the stage: plan, run in parallel, aggregate, write.
"""
