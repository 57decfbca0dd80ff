# Each stage lists the code it runs in deps (its import closure): tests/test_dvc_deps.py checks it.
stages:
  collect:
    foreach: [source, confounded, original, colour_view, suite_probe]
    do:
      cmd: dill collect --split ${item}
      deps:
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/errors.py
        - dill_cli/interface.py
        - dill_cli/names.py
        - dill_cli/parallel.py
        - dill_cli/data/__init__.py
        - dill_cli/data/collect.py
        - dill_cli/data/collect_summary.py
        - dill_cli/data/store.py
        - dill_cli/sim
      params:
        - collect.seed
        - collect.resolution
        - collect.max_retries
        - collect.out_dir
        - collect.suite
        - collect.${item}
      outs:
        - data/${item}.h5
        - reports/collect/${item}_tasks.json:
            cache: false
      metrics:
        - reports/collect/${item}.json:
            cache: false
  augment:
    cmd: dill augment
    deps:
      - data/source.h5
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/interface.py
      - dill_cli/names.py
      - dill_cli/parallel.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/augment.py
      - dill_cli/data/augment_summary.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/sim
      - dill_cli/transforms
    params:
      - augment.seed
      - augment.data_dir
      - augment.textures
      - augment.views
      - augment.pairs
    outs:
      - data/textures.npz
      - data/source_views.h5
      - data/pairs.npz
      - reports/augment/preview.png:
          cache: false
    metrics:
      - reports/augment/summary.json:
          cache: false
  pretrain-encoder:
    cmd: dill pretrain-encoder
    deps:
      - data/pairs.npz
      - data/textures.npz
      - data/source.h5
      - data/source_views.h5
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/models
      - dill_cli/sim/__init__.py
      - dill_cli/sim/base.py
      - dill_cli/sim/recording.py
      - dill_cli/train/__init__.py
      - dill_cli/train/artifact.py
      - dill_cli/train/distributed.py
      - dill_cli/train/encoder.py
      - dill_cli/train/encoder_summary.py
      - dill_cli/train/loop.py
      - dill_cli/train/plots.py
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/pairs.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - pretrain_encoder
    outs:
      - data/encoder/encoder.pt
      - reports/encoder/loss.png:
          cache: false
      - reports/encoder/history.json:
          cache: false
    metrics:
      - reports/encoder/metrics.json:
          cache: false
  probe-encoder:
    foreach: [task, domain]
    do:
      cmd: dill probe --repr ${item}
      deps:
        - data/encoder/encoder.pt
        - data/pairs.npz
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/probe/__init__.py
        - dill_cli/probe/similarity.py
        - dill_cli/probe/similarity_summary.py
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - probe.seed
        - probe.data_dir
        - probe.encoder
        - probe.clips_per_episode
        - probe.conditions
      outs:
        - reports/probe/${item}_hist.png:
            cache: false
      metrics:
        - reports/probe/${item}.json:
            cache: false
  pretrain-entangled:     # the entangled_la variant's target encoder (plain time-contrastive, keeps domain cues)
    cmd: dill pretrain-encoder --objective entangled
    deps:
      - data/pairs.npz
      - data/source.h5
      - data/source_views.h5
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/models
      - dill_cli/sim/__init__.py
      - dill_cli/sim/base.py
      - dill_cli/sim/recording.py
      - dill_cli/train/__init__.py
      - dill_cli/train/artifact.py
      - dill_cli/train/distributed.py
      - dill_cli/train/encoder.py
      - dill_cli/train/encoder_summary.py
      - dill_cli/train/loop.py
      - dill_cli/train/plots.py
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/pairs.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - pretrain_encoder
    outs:
      - data/encoder_entangled/encoder.pt
      - reports/encoder_entangled/loss.png:
          cache: false
      - reports/encoder_entangled/history.json:
          cache: false
    metrics:
      - reports/encoder_entangled/metrics.json:
          cache: false
  pretrain-policy:        # every variant some tuning stage starts from (study.pretrain_variants)
    foreach: ${study.pretrain_variants}
    do:
      cmd: dill pretrain-policy --variant ${item}
      deps:
        - data/source.h5
        - data/source_views.h5
        - data/textures.npz
        - data/encoder/encoder.pt
        - data/encoder_entangled/encoder.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/policy_summary.py
        - dill_cli/train/variants.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - policy
        - pretrain_policy
      outs:
        - data/policy/${item}/pretrain/policy.pt
      metrics:
        - reports/policy/${item}/pretrain.json:
            cache: false
      plots:
        - reports/policy/${item}/pretrain_loss.png:
            cache: false
  finetune-confounded:    # shortcut diagnostic: every variant
    foreach: ${study.variants}
    do:
      cmd: dill finetune --variant ${item} --split confounded
      deps:
        - data/confounded.h5
        - data/policy/${item}/pretrain/policy.pt
        - data/encoder/encoder.pt
        - data/encoder_entangled/encoder.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/policy_summary.py
        - dill_cli/train/variants.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - policy
        - finetune
      outs:
        - data/policy/${item}/confounded/policy.pt
      metrics:
        - reports/policy/${item}/confounded.json:
            cache: false
      plots:
        - reports/policy/${item}/confounded_loss.png:
            cache: false
  finetune-original:      # visual robustness: the variants of study.robustness_variants
    foreach: ${study.robustness_variants}
    do:
      cmd: dill finetune --variant ${item} --split original
      deps:
        - data/original.h5
        - data/policy/${item}/pretrain/policy.pt
        - data/encoder/encoder.pt
        - data/encoder_entangled/encoder.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/policy_summary.py
        - dill_cli/train/variants.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - policy
        - finetune
      outs:
        - data/policy/${item}/original/policy.pt
      metrics:
        - reports/policy/${item}/original.json:
            cache: false
      plots:
        - reports/policy/${item}/original_loss.png:
            cache: false
  finetune-colour-view:   # colour-view protocol (paper Sec. 4.4): the variants of study.colour_view_variants
    foreach: ${study.colour_view_variants}
    do:
      cmd: dill finetune --variant ${item} --split colour_view
      deps:
        - data/colour_view.h5
        - data/policy/${item}/pretrain/policy.pt
        - data/encoder/encoder.pt
        - data/encoder_entangled/encoder.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/policy_summary.py
        - dill_cli/train/variants.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - policy
        - finetune
      outs:
        - data/policy/${item}/colour_view/policy.pt
      metrics:
        - reports/policy/${item}/colour_view.json:
            cache: false
      plots:
        - reports/policy/${item}/colour_view_loss.png:
            cache: false
  evaluate-shortcut:      # closed-loop shortcut diagnostic of every variant tuned on the confounded split
    foreach: ${study.variants}
    do:
      cmd: dill evaluate --protocol shortcut --policy data/policy/${item}/confounded/policy.pt --run ${item}
      deps:
        - data/policy/${item}/confounded/policy.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/parallel.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/eval
        - dill_cli/models
        - dill_cli/remote
        - dill_cli/sim
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - evaluate.seed
        - evaluate.suite
        - evaluate.max_steps
        - evaluate.shortcut
      metrics:
        - reports/eval/${item}/shortcut.json:
            cache: false
  evaluate-robustness:    # visual robustness of the variants tuned on the original split (Noise: the SA transforms, not zero-shot)
    foreach: ${study.robustness_variants}
    do:
      cmd: dill evaluate --protocol robustness --policy data/policy/${item}/original/policy.pt --run ${item}
      deps:
        - data/policy/${item}/original/policy.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/parallel.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/eval
        - dill_cli/models
        - dill_cli/remote
        - dill_cli/sim
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - evaluate.seed
        - evaluate.suite
        - evaluate.max_steps
        - evaluate.robustness
      metrics:
        - reports/eval/${item}/robustness.json:
            cache: false
  evaluate-colour-view:   # swapped colour-view pairing of the variants tuned on the colour-view split
    foreach: ${study.colour_view_variants}
    do:
      cmd: dill evaluate --protocol colour_view --policy data/policy/${item}/colour_view/policy.pt --run ${item}_colour_view
      deps:
        - data/policy/${item}/colour_view/policy.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/parallel.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/eval
        - dill_cli/models
        - dill_cli/remote
        - dill_cli/sim
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - evaluate.seed
        - evaluate.max_steps
        - evaluate.colour_view
      metrics:
        - reports/eval/${item}_colour_view/colour_view.json:
            cache: false
  # The headline comparison over training seeds (study.seeds x study.seed_variants): the same commands as
  # finetune-confounded and evaluate-shortcut, with the seed set and the files under
  # data/policy_seeds/s<seed>/, reports/policy_seeds/s<seed>/ and reports/eval_seeds/<variant>_s<seed>/.
  # A seed covers the tuning (its initial weights when finetune.init is scratch, the default, and its
  # batches); a pretrained start (finetune.init: pretrain) is the one run's (finetune.start_dir), so no
  # seed pretrains again: the default tunes the confounded split from scratch, and pretraining each seed
  # cost a pretrain-policy run per seed whose policy nothing read. The encoders stay one run too.
  # The one-run stages are the comparison's seed finetune.seed (the report reads the seed they record), so
  # study.seeds lists only the seeds besides it.
  finetune-confounded-seeds:
    matrix:
      variant: ${study.seed_variants}
      seed: ${study.seeds}
    cmd: dill finetune --variant ${item.variant} --split confounded --set finetune.seed=${item.seed}
      --set finetune.out_dir=data/policy_seeds/s${item.seed}
      --set finetune.reports_dir=reports/policy_seeds/s${item.seed}
      --set finetune.start_dir=data/policy
    deps:
      - data/confounded.h5
      - data/policy/${item.variant}/pretrain/policy.pt
      - data/encoder/encoder.pt
      - data/encoder_entangled/encoder.pt
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/inference.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/models
      - dill_cli/sim/__init__.py
      - dill_cli/sim/base.py
      - dill_cli/sim/recording.py
      - dill_cli/train/__init__.py
      - dill_cli/train/distributed.py
      - dill_cli/train/encoder.py
      - dill_cli/train/loop.py
      - dill_cli/train/plots.py
      - dill_cli/train/policy.py
      - dill_cli/train/policy_data.py
      - dill_cli/train/policy_summary.py
      - dill_cli/train/variants.py
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/pairs.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - policy
      - finetune
    outs:
      - data/policy_seeds/s${item.seed}/${item.variant}/confounded/policy.pt
    metrics:
      - reports/policy_seeds/s${item.seed}/${item.variant}/confounded.json:
          cache: false
    plots:
      - reports/policy_seeds/s${item.seed}/${item.variant}/confounded_loss.png:
          cache: false
  evaluate-shortcut-seeds:
    matrix:
      variant: ${study.seed_variants}
      seed: ${study.seeds}
    cmd: dill evaluate --protocol shortcut --policy data/policy_seeds/s${item.seed}/${item.variant}/confounded/policy.pt
      --run ${item.variant}_s${item.seed} --set evaluate.reports_dir=reports/eval_seeds
    deps:
      - data/policy_seeds/s${item.seed}/${item.variant}/confounded/policy.pt
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/errors.py
      - dill_cli/inference.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/parallel.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/eval
      - dill_cli/models
      - dill_cli/remote
      - dill_cli/sim
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - evaluate.seed
      - evaluate.suite
      - evaluate.max_steps
      - evaluate.shortcut
    metrics:
      - reports/eval_seeds/${item.variant}_s${item.seed}/shortcut.json:
          cache: false
  # The paper's pipeline (study.pipeline_variants; rows <variant>_pretrained): the same tuning as the rows above,
  # but from the variant's pretrained policy (pretrain-policy: the source collection with the variant's augmentation,
  # L_policy), over finetune.seed (the one run) and study.seeds; files under <variant>_pretrained/.
  finetune-pipeline:      # the paper's pipeline rows (study.pipeline_variants): tuned on the confounded split from the pretrained policy
    foreach: ${study.pipeline_variants}
    do:
      cmd: dill finetune --variant ${item} --split confounded --run ${item}_pretrained --set finetune.init=pretrain
      deps:
        - data/confounded.h5
        - data/policy/${item}/pretrain/policy.pt
        - data/encoder/encoder.pt
        - data/encoder_entangled/encoder.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/models
        - dill_cli/sim/__init__.py
        - dill_cli/sim/base.py
        - dill_cli/sim/recording.py
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/policy_summary.py
        - dill_cli/train/variants.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - policy
        - finetune
      outs:
        - data/policy/${item}_pretrained/confounded/policy.pt
      metrics:
        - reports/policy/${item}_pretrained/confounded.json:
            cache: false
      plots:
        - reports/policy/${item}_pretrained/confounded_loss.png:
            cache: false
  finetune-pipeline-seeds:
    matrix:
      variant: ${study.pipeline_variants}
      seed: ${study.seeds}
    cmd: dill finetune --variant ${item.variant} --split confounded --run ${item.variant}_pretrained
      --set finetune.init=pretrain --set finetune.seed=${item.seed}
      --set finetune.out_dir=data/policy_seeds/s${item.seed}
      --set finetune.reports_dir=reports/policy_seeds/s${item.seed}
      --set finetune.start_dir=data/policy
    deps:
      - data/confounded.h5
      - data/policy/${item.variant}/pretrain/policy.pt
      - data/encoder/encoder.pt
      - data/encoder_entangled/encoder.pt
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/inference.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/models
      - dill_cli/sim/__init__.py
      - dill_cli/sim/base.py
      - dill_cli/sim/recording.py
      - dill_cli/train/__init__.py
      - dill_cli/train/distributed.py
      - dill_cli/train/encoder.py
      - dill_cli/train/loop.py
      - dill_cli/train/plots.py
      - dill_cli/train/policy.py
      - dill_cli/train/policy_data.py
      - dill_cli/train/policy_summary.py
      - dill_cli/train/variants.py
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/pairs.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - policy
      - finetune
    outs:
      - data/policy_seeds/s${item.seed}/${item.variant}_pretrained/confounded/policy.pt
    metrics:
      - reports/policy_seeds/s${item.seed}/${item.variant}_pretrained/confounded.json:
          cache: false
    plots:
      - reports/policy_seeds/s${item.seed}/${item.variant}_pretrained/confounded_loss.png:
          cache: false
  evaluate-pipeline:      # the shortcut diagnostic of the pipeline rows
    foreach: ${study.pipeline_variants}
    do:
      cmd: dill evaluate --protocol shortcut --policy data/policy/${item}_pretrained/confounded/policy.pt --run ${item}_pretrained
      deps:
        - data/policy/${item}_pretrained/confounded/policy.pt
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/parallel.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/eval
        - dill_cli/models
        - dill_cli/remote
        - dill_cli/sim
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - evaluate.seed
        - evaluate.suite
        - evaluate.max_steps
        - evaluate.shortcut
      metrics:
        - reports/eval/${item}_pretrained/shortcut.json:
            cache: false
  evaluate-pipeline-seeds:
    matrix:
      variant: ${study.pipeline_variants}
      seed: ${study.seeds}
    cmd: dill evaluate --protocol shortcut --policy data/policy_seeds/s${item.seed}/${item.variant}_pretrained/confounded/policy.pt
      --run ${item.variant}_pretrained_s${item.seed} --set evaluate.reports_dir=reports/eval_seeds
    deps:
      - data/policy_seeds/s${item.seed}/${item.variant}_pretrained/confounded/policy.pt
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/devices.py
      - dill_cli/errors.py
      - dill_cli/inference.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/names.py
      - dill_cli/parallel.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/eval
      - dill_cli/models
      - dill_cli/remote
      - dill_cli/sim
      - dill_cli/transforms/__init__.py
      - dill_cli/transforms/_common.py
      - dill_cli/transforms/appearance.py
      - dill_cli/transforms/camera.py
      - dill_cli/transforms/chunk.py
      - dill_cli/transforms/degradation.py
      - dill_cli/transforms/eta.py
      - dill_cli/transforms/registry.py
      - dill_cli/transforms/textures.py
      - dill_cli/transforms/viewpoint.py
    params:
      - evaluate.seed
      - evaluate.suite
      - evaluate.max_steps
      - evaluate.shortcut
    metrics:
      - reports/eval_seeds/${item.variant}_pretrained_s${item.seed}/shortcut.json:
          cache: false
  report:                 # reports/results.md, results.json and figures: every table beside the paper's numbers
    cmd: dill report
    deps:                 # the other stages' metrics, by directory (whatever variants the study runs)
      - reports/collect
      - reports/augment
      - reports/encoder
      - reports/encoder_entangled
      - reports/probe
      - reports/policy
      - reports/eval
      - reports/policy_seeds
      - reports/eval_seeds
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/errors.py
      - dill_cli/names.py
      - dill_cli/eval/__init__.py
      - dill_cli/eval/stats.py
      - dill_cli/probe/__init__.py
      - dill_cli/probe/suite_table.py
      - dill_cli/report
      - dill_cli/train/__init__.py
      - dill_cli/train/variants.py
    params:
      - report
      - study
    outs:
      - reports/results.md:
          cache: false
      - reports/results.json:
          cache: false
      - reports/figures/shortcut.png:
          cache: false
      - reports/figures/shortcut_conditions.png:
          cache: false
      - reports/figures/robustness.png:
          cache: false
  probe-final:            # similarity + linear probes of the action-conditioning latent
    foreach: ${study.probe_variants}
    do:
      cmd: dill probe --repr final --policy data/policy/${item}/confounded/policy.pt --run ${item}
      deps:
        - data/policy/${item}/confounded/policy.pt
        - data/confounded.h5
        - data/original.h5
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/devices.py
        - dill_cli/errors.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/names.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/eval/__init__.py
        - dill_cli/eval/perturbations.py
        - dill_cli/models
        - dill_cli/probe/__init__.py
        - dill_cli/probe/final.py
        - dill_cli/probe/final_summary.py
        - dill_cli/probe/linear.py
        - dill_cli/probe/similarity.py
        - dill_cli/sim
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/transforms/__init__.py
        - dill_cli/transforms/_common.py
        - dill_cli/transforms/appearance.py
        - dill_cli/transforms/camera.py
        - dill_cli/transforms/chunk.py
        - dill_cli/transforms/degradation.py
        - dill_cli/transforms/eta.py
        - dill_cli/transforms/pairs.py
        - dill_cli/transforms/registry.py
        - dill_cli/transforms/textures.py
        - dill_cli/transforms/viewpoint.py
      params:
        - probe.seed
        - probe.final
      outs:
        - reports/probe/final_${item}_hist.png:
            cache: false
      metrics:
        - reports/probe/final_${item}.json:
            cache: false
  probe-suite:            # do the frozen encoder's latents follow the task or the view, on the suite's own frames?
    foreach: [encoder, encoder_entangled]
    do:
      cmd: dill probe --repr task --on suite --encoder data/${item}/encoder.pt --run ${item}
      deps:
        - data/${item}/encoder.pt
        - data/suite_probe.h5
        - data/confounded.h5
        - data/original.h5
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/eval/__init__.py
        - dill_cli/eval/perturbations.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/models
        - dill_cli/names.py
        - dill_cli/probe/__init__.py
        - dill_cli/probe/final.py
        - dill_cli/probe/linear.py
        - dill_cli/probe/similarity.py
        - dill_cli/probe/suite.py
        - dill_cli/probe/suite_summary.py
        - dill_cli/probe/suite_table.py
        - dill_cli/sim
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/variants.py
        - dill_cli/transforms
      params:
        - probe.suite
      outs:
        - reports/probe/suite_${item}.png:
            cache: false
      metrics:
        - reports/probe/suite_${item}.json:
            cache: false
  probe-suite-state:      # the same probe of dill_oracle's privileged target (a check: it must follow the task)
    cmd: dill probe --repr state --on suite
    deps:
      - data/encoder/encoder.pt
      - data/suite_probe.h5
      - data/confounded.h5
      - data/original.h5
      - dill_cli/__init__.py
      - dill_cli/atomic.py
      - dill_cli/checkpoints.py
      - dill_cli/cli.py
      - dill_cli/config
      - dill_cli/console.py
      - dill_cli/data/__init__.py
      - dill_cli/data/action_stats.py
      - dill_cli/data/pairs.py
      - dill_cli/data/store.py
      - dill_cli/devices.py
      - dill_cli/digest.py
      - dill_cli/errors.py
      - dill_cli/eval/__init__.py
      - dill_cli/eval/perturbations.py
      - dill_cli/inference.py
      - dill_cli/interface.py
      - dill_cli/losses.py
      - dill_cli/models
      - dill_cli/names.py
      - dill_cli/probe/__init__.py
      - dill_cli/probe/final.py
      - dill_cli/probe/linear.py
      - dill_cli/probe/similarity.py
      - dill_cli/probe/suite.py
      - dill_cli/probe/suite_summary.py
      - dill_cli/probe/suite_table.py
      - dill_cli/sim
      - dill_cli/train/__init__.py
      - dill_cli/train/distributed.py
      - dill_cli/train/encoder.py
      - dill_cli/train/loop.py
      - dill_cli/train/plots.py
      - dill_cli/train/policy.py
      - dill_cli/train/policy_data.py
      - dill_cli/train/variants.py
      - dill_cli/transforms
    params:
      - probe.suite
    outs:
      - reports/probe/suite_oracle_state.png:
          cache: false
    metrics:
      - reports/probe/suite_oracle_state.json:
          cache: false
  probe-suite-policy:     # the same probe of a tuned policy's z_look and z_curr
    foreach: ${study.probe_variants}
    do:
      cmd: dill probe --repr final --on suite --policy data/policy/${item}/confounded/policy.pt --run ${item}
      deps:
        - data/policy/${item}/confounded/policy.pt
        - data/suite_probe.h5
        - data/confounded.h5
        - data/original.h5
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/eval/__init__.py
        - dill_cli/eval/perturbations.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/models
        - dill_cli/names.py
        - dill_cli/probe/__init__.py
        - dill_cli/probe/final.py
        - dill_cli/probe/linear.py
        - dill_cli/probe/similarity.py
        - dill_cli/probe/suite.py
        - dill_cli/probe/suite_summary.py
        - dill_cli/probe/suite_table.py
        - dill_cli/sim
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/variants.py
        - dill_cli/transforms
      params:
        - probe.suite
      outs:
        - reports/probe/suite_${item}.png:
            cache: false
      metrics:
        - reports/probe/suite_${item}.json:
            cache: false

  probe-suite-pipeline:   # the same probe of the pipeline rows (links 1 and 3 of the verdict)
    foreach: ${study.pipeline_variants}
    do:
      cmd: dill probe --repr final --on suite --policy data/policy/${item}_pretrained/confounded/policy.pt --run ${item}_pretrained
      deps:
        - data/policy/${item}_pretrained/confounded/policy.pt
        - data/suite_probe.h5
        - data/confounded.h5
        - data/original.h5
        - dill_cli/__init__.py
        - dill_cli/atomic.py
        - dill_cli/checkpoints.py
        - dill_cli/cli.py
        - dill_cli/config
        - dill_cli/console.py
        - dill_cli/data/__init__.py
        - dill_cli/data/action_stats.py
        - dill_cli/data/pairs.py
        - dill_cli/data/store.py
        - dill_cli/devices.py
        - dill_cli/digest.py
        - dill_cli/errors.py
        - dill_cli/eval/__init__.py
        - dill_cli/eval/perturbations.py
        - dill_cli/inference.py
        - dill_cli/interface.py
        - dill_cli/losses.py
        - dill_cli/models
        - dill_cli/names.py
        - dill_cli/probe/__init__.py
        - dill_cli/probe/final.py
        - dill_cli/probe/linear.py
        - dill_cli/probe/similarity.py
        - dill_cli/probe/suite.py
        - dill_cli/probe/suite_summary.py
        - dill_cli/probe/suite_table.py
        - dill_cli/sim
        - dill_cli/train/__init__.py
        - dill_cli/train/distributed.py
        - dill_cli/train/encoder.py
        - dill_cli/train/loop.py
        - dill_cli/train/plots.py
        - dill_cli/train/policy.py
        - dill_cli/train/policy_data.py
        - dill_cli/train/variants.py
        - dill_cli/transforms
      params:
        - probe.suite
      outs:
        - reports/probe/suite_${item}_pretrained.png:
            cache: false
      metrics:
        - reports/probe/suite_${item}_pretrained.json:
            cache: false