"""``dill report``: paper-style tables (markdown) and figures (PNG) from the metrics files.

* :mod:`~dill_cli.report.paper` — the paper's reference numbers, transcribed from the tex;
* :mod:`~dill_cli.report.inputs` — where the stages write their metrics, read defensively;
* :mod:`~dill_cli.report.tables` — markdown tables, ours beside the paper's;
* :mod:`~dill_cli.report.figures` — bars with Wilson intervals (matplotlib, Agg);
* :mod:`~dill_cli.report.run` — the stage: :func:`~dill_cli.report.run.run_report`.
"""
