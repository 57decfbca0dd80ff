"""``dill report``: paper-style tables (markdown), their numbers (``results.json``) and figures (PNG)
from the metrics files.

* :mod:`~dill_cli.report.paper` — the paper's reference numbers, transcribed from the tex;
* :mod:`~dill_cli.report.inputs` — where the stages write their metrics, read defensively;
* :mod:`~dill_cli.report.tables` — markdown tables, ours beside the paper's (the seeded variants' shortcut
  rows as means over training seeds), each recording the numbers it formats for ``results.json``;
* :mod:`~dill_cli.report.figures` — bars with Wilson intervals (matplotlib, Agg);
* :mod:`~dill_cli.report.run` — the stage: :func:`~dill_cli.report.run.run_report`.
"""
