"""The ``report`` section: ``dill report``'s inputs and outputs."""

from __future__ import annotations

from dataclasses import dataclass

from dill_cli import names
from dill_cli.config.loader import _require, check_variant, params_section


@params_section("report")
@dataclass
class ReportConfig:
    """``dill report``: paper-style tables and figures from the stages' metrics files (``dill_cli.report``)."""

    #: where the stages' metrics are: collect/, augment/, encoder/, encoder_entangled/, probe/, policy/, eval/,
    #: and costs.json (benchmarks/bench_policy_cost.py --json)
    reports_dir: str = "reports"
    out: str = "reports/results.md"
    figures_dir: str = "reports/figures"
    #: the final-latent probes listed (paper App. C.2/C.3: Base VLA and DILL), probe/final_<variant>.json
    #: (DVC's run name) or probe/final_<variant>_<split>.json (the CLI's default); null: study.probe_variants
    final_probe_variants: list[str] | None = None
    final_probe_split: str = "confounded"  # the split those policies were tuned on
    #: hand-kept log of the training changes tried and what they moved, included verbatim (null: none)
    study_log: str | None = "docs/study_log.md"
    #: a line printed above everything else in results.md and kept in results.json (e.g. the quick profile's
    #: "not a result"); null: none
    stamp: str | None = None

    def validate(self) -> None:
        _require(self.stamp is None or (isinstance(self.stamp, str) and self.stamp.strip() != ""
                                        and "\n" not in self.stamp), "report.stamp", "must be one line of text or null")
        for v in self.final_probe_variants or []:
            check_variant(v)
        _require(self.final_probe_split in names.SPLITS, "report.final_probe_split",
                 f"must be one of {', '.join(names.SPLITS)}")
        _require(self.out.endswith(".md"), "report.out", "must be a markdown file (.md)")
