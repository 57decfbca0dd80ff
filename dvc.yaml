stages:
  collect:
    foreach: [source, confounded, original]
    do:
      cmd: dill collect --split ${item}
      deps:
        - dill_cli/sim
        - dill_cli/data/collect.py
        - dill_cli/data/store.py
      params:
        - collect.seed
        - collect.resolution
        - collect.max_retries
        - collect.out_dir
        - collect.${item}
      outs:
        - data/${item}.h5
        - reports/collect/${item}_tasks.json:
            cache: false
      metrics:
        - reports/collect/${item}.json:
            cache: false
