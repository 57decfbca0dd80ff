"""``dill probe --repr final``'s summary tables: the similarity of a policy's [z_look; z_curr] on held-out scenes
and the cross-task linear probes of domain labels (beside the stage, so that editing them re-runs only the
final-latent probe stages)."""

from __future__ import annotations

from rich.table import Table


def final_tables(r: dict, reports_dir: str) -> tuple[Table, Table]:
    """The similarity table and the linear-probe table of :func:`dill_cli.probe.final.run_probe_final`'s result ``r``."""
    pol = r["policy"]
    trained = ", ".join(str(x) for x in (pol["variant"], pol["stage"], pol["split"]) if x)
    sim = Table(title=f"dill probe --repr final — {r['run']} ({trained}): {r['items']} items of {r['scenes']} "
                      f"held-out scenes x {r['conditions']} unseen conditions, {r['seconds']['total']:.0f} s")
    for col in ("latent", "task-pair sim", "domain-pair sim", "gap", "pairs (task/domain)"):
        sim.add_column(col, justify="left" if col == "latent" else "right")
    for label, s in ((f"\\[z_look; z_curr] ({r['latent_dim']}-d)", r), ("  mean-centred", r["similarity_centered"])):
        sim.add_row(label, f"{s['task_pair_mean']:.3f}", f"{s['domain_pair_mean']:.3f}", f"{s['gap']:+.3f}",
                    f"{s['task_pairs']}/{s['domain_pairs']}")
    sim.caption = ("conditions: camera azimuth, lights, background (simulator) + an image transform; "
                   "gap = task - domain, > 0: task-centric")
    lin = Table(title="cross-task linear probes of domain labels (lower accuracy = less domain information)")
    for col in ("label", "classes", "L -> R", "R -> L", "accuracy", "chance", "above chance"):
        lin.add_column(col, justify="left" if col == "label" else "right", no_wrap=True)
    for name, p in r["linear_probes"].items():
        lin.add_row(name, str(p["num_classes"]), f"{p['L_to_R']['accuracy']:.1%}", f"{p['R_to_L']['accuracy']:.1%}",
                    f"{p['accuracy']:.1%}", f"{p['chance']:.1%}", f"{100 * p['above_chance']:+.1f} pt")
    m = r["linear_probe_mean"]
    lin.add_row("mean", "", "", "", f"{m['accuracy']:.1%}", f"{m['chance']:.1%}", f"{100 * m['above_chance']:+.1f} pt")
    classes = "; ".join(f"{name}: {', '.join(p['classes'])}" for name, p in r["linear_probes"].items())
    lin.caption = (f"logistic regression fit on Task-L scenes, tested on Task-R (L -> R) and the reverse; chance: "
                   f"the test set's majority class\n{classes}\nmetrics: {reports_dir}/final_{r['run']}.json, "
                   f"histograms: {reports_dir}/final_{r['run']}_hist.png")
    return sim, lin
