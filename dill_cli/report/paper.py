"""The paper's reference numbers, transcribed from its LaTeX source (:data:`SOURCE` names the paper).

These are the **paper's** results (LIBERO / LIBERO-Plus, Qwen2.5-VL + V-JEPA 2 on A100s), shown
beside ours in ``reports/results.md`` for comparison only. Nothing here is a result of this
toolkit; every number of ours comes from a metrics file. Rates are fractions in [0, 1]; each
block names the tex label it was copied from. Keys are our variant names
(:data:`dill_cli.train.variants.VARIANTS`).
"""

from __future__ import annotations

#: where the numbers come from: the paper, by title (its source names no arXiv id)
SOURCE = ("*Disentangling Spurious Correlations in Vision-Language-Action Models via Predicting "
          "Domain-Invariant Latent Lookahead* (Kim et al.)")

#: The shortcut-diagnostic bar chart (``fig:libero_shortcut_bar``, Sec. 4.1): the numbers are
#: printed in the TikZ source (``\crdiagrow{model}{y}{shortcut degree}{OOD success}...``).
#: OOD success is the counter-OOD success (the swapped task-view compositions).
SHORTCUT_FIGURE: dict = {
    "label": "fig:libero_shortcut_bar",
    "rows": {
        "base": {"shortcut_degree": 0.73, "counter_ood": 0.00},
        "entangled_la": {"shortcut_degree": 0.65, "counter_ood": 0.00},
        "dill_wo_ch": {"shortcut_degree": 0.06, "counter_ood": 0.44},
        "dill": {"shortcut_degree": 0.05, "counter_ood": 0.58},
    },
    #: external models in the same figure (no counterpart here)
    "external": {
        "MiniVLA": {"shortcut_degree": 1.00, "counter_ood": 0.00},
        "π0": {"shortcut_degree": 0.60, "counter_ood": 0.00},
    },
}

#: The ablation table (``tab:app_libero_shortcut_ablations``, App. B.2): in-dist, center-OOD,
#: counter-OOD success, their average and the shortcut degree. DILL-Current is not in it.
ABLATION: dict = {
    "label": "tab:app_libero_shortcut_ablations",
    "rows": {
        "base": {"in_dist": 0.68, "center_ood": 0.22, "counter_ood": 0.00, "average": 0.30, "shortcut_degree": 0.73},
        "base_sa": {"in_dist": 0.82, "center_ood": 0.10, "counter_ood": 0.02, "average": 0.31, "shortcut_degree": 0.69},
        "entangled_la": {"in_dist": 0.76, "center_ood": 0.24, "counter_ood": 0.00, "average": 0.33,
                         "shortcut_degree": 0.65},
        "dill_wo_ch": {"in_dist": 0.60, "center_ood": 0.44, "counter_ood": 0.44, "average": 0.49,
                       "shortcut_degree": 0.06},
        "dill_wo_la": {"in_dist": 0.50, "center_ood": 0.62, "counter_ood": 0.62, "average": 0.58,
                       "shortcut_degree": 0.03},
        "dill": {"in_dist": 0.66, "center_ood": 0.62, "counter_ood": 0.58, "average": 0.62, "shortcut_degree": 0.05},
    },
}

#: The real-world table (``tab:real_world_main``, Sec. 4.4): counterfactual (CTF) success and
#: shortcut degree (SD) of the colour-view diagnostic; the only place DILL-Current appears.
REAL_WORLD: dict = {
    "label": "tab:real_world_main",
    "rows": {
        "base": {"ctf": 0.297, "sd": 0.472},
        "dill_current": {"ctf": 0.833, "sd": 0.000},
        "dill": {"ctf": 0.802, "sd": 0.000},
    },
}

#: Zero-shot visual robustness on LIBERO-Plus (``tab:liberoplus_visual_only``, Sec. 4.2):
#: success per category and its drop from Original (points of rate, as fractions); Average is
#: the unweighted mean over the four categories. The architecture-matched baseline row of the
#: table is "Base VLA + SA" (the paper has no plain Base VLA row there).
ROBUSTNESS: dict = {
    "label": "tab:liberoplus_visual_only",
    "rows": {
        "base_sa": {"original": 0.820, "camera": 0.393, "light": 0.568, "bg": 0.505, "noise": 0.063, "average": 0.382,
                    "drops": {"camera": 0.427, "light": 0.252, "bg": 0.315, "noise": 0.757, "average": 0.438}},
        "dill": {"original": 0.816, "camera": 0.684, "light": 0.694, "bg": 0.700, "noise": 0.687, "average": 0.691,
                 "drops": {"camera": 0.132, "light": 0.122, "bg": 0.116, "noise": 0.129, "average": 0.125}},
    },
}

#: Pairwise latent similarity (mean cosine similarity of task pairs and domain pairs, and the gap
#: task - domain). The encoder rows are from the text of Sec. 4.3 (``sec:repr``, the numbers of
#: ``fig:vla_latent_similarity_main``); their gaps are derived here (the paper prints no gap for
#: them). The final-latent rows are ``tab:app_final_latent_similarity_summary`` (App. C.2).
LATENT: dict = {
    "labels": ("sec:repr", "tab:app_final_latent_similarity_summary"),
    "rows": {
        "task_encoder": {"task_pair": 0.88, "domain_pair": 0.35, "gap": 0.53, "gap_derived": True},
        "domain_encoder": {"task_pair": 0.34, "domain_pair": 0.94, "gap": -0.60, "gap_derived": True},
        "base": {"task_pair": 0.52, "domain_pair": 0.70, "gap": -0.18, "gap_derived": False},
        "dill": {"task_pair": 0.94, "domain_pair": 0.55, "gap": 0.39, "gap_derived": False},
    },
}

#: Cross-task linear probes of viewpoint / lighting / sensor-noise labels from the final latent
#: (``app:domain_linear_probes``, App. C.3, text only): the mean accuracy over the three probes
#: and the chance reference. The paper gives no per-probe numbers.
LINEAR_PROBES: dict = {
    "label": "app:domain_linear_probes",
    "mean_accuracy": {"base": 0.644, "dill": 0.254},
    "chance": 0.217,
}

#: Training and inference costs (``tab:app_computational_cost``, App. A.6).
COSTS: dict = {
    "label": "tab:app_computational_cost",
    "tuning_cost_ratio": {"base": 1.00, "dill": 1.42},
    "peak_memory_gb": {"base": 20.9, "dill": 22.4},
    "latency_ms": {"base": 69.9, "dill": 70.2},
    "latency_chunk": 30,  # actions per chunk of the latency measurement
    "encoder_pretraining": "273 A100 GPU-hours, once",
}
