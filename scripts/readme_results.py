"""Write the README's results block from the default run's committed report, so it is never hand-edited.

    python scripts/readme_results.py            # rewrite the block of README.md
    python scripts/readme_results.py --check    # exit 1 when README.md's block differs (tests/test_readme_results.py)
    python scripts/readme_results.py --publish RUN_DIR   # first copy a default run's report into docs/

``--publish`` copies ``RUN_DIR/reports/results.{md,json}`` to ``docs/``, the figures and histograms they show
to ``docs/img/results/`` (the markdown's links rewritten to point there) and ``RUN_DIR/reports/time.txt``
to ``docs/repro_time.txt``: run the study as ``/usr/bin/time -v -o reports/time.txt make repro``.

Reads ``docs/results.json`` (``dill report``'s machine-readable copy, keys in docs/results-json.md) and
``docs/repro_time.txt`` (``/usr/bin/time -v make repro`` of the same run), and replaces the lines between
``<!-- results:begin -->`` and ``<!-- results:end -->`` of README.md.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path

from dill_cli.report.tables import DASH, fmt_float, fmt_rate, md_table

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
CONDITIONS = (("in_dist", "in-dist"), ("center_ood", "center OOD"), ("counter_ood", "counter OOD"))
CATEGORIES = ("original", "camera", "light", "bg", "noise")


def frac(r: dict | None) -> str:
    """A shortcut degree as the paper prints it, a fraction: ``0.58 [0.44, 0.71]``, or a dash."""
    if not isinstance(r, dict) or r.get("rate") is None:
        return DASH
    out = fmt_float(r["rate"])
    return out + (f" [{fmt_float(r['low'])}, {fmt_float(r['high'])}]" if r.get("low") is not None
                  and r.get("high") is not None else "")


def repro_time(path: Path) -> tuple[str, str]:
    """(elapsed, peak memory) of a ``/usr/bin/time -v`` report."""
    text = path.read_text()
    elapsed = re.search(r"Elapsed \(wall clock\) time.*?: (\S+)", text)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    h_m_s = elapsed.group(1).split(":") if elapsed else []
    secs = sum(float(x) * 60 ** i for i, x in enumerate(reversed(h_m_s)))
    return (f"{secs / 60:.0f} min" if h_m_s else "—", f"{int(rss.group(1)) / 1024 ** 2:.2f} GiB" if rss else "—")


def shortcut_rows(doc: dict) -> list[str]:
    """The study's from-scratch variants, then its pipeline rows (``<variant>_pretrained``), those it has."""
    from dill_cli.names import PIPELINE_SUFFIX

    names = list(doc["study"]["variants"]) + [v + PIPELINE_SUFFIX for v in doc["study"].get("pipeline_variants", [])]
    return [v for v in dict.fromkeys(names) if v in doc["shortcut"]]


def shortcut_table(doc: dict) -> str:
    rows = []
    for v in shortcut_rows(doc):
        e = doc["shortcut"][v]
        if e["seeds"] is None:
            runs = [("1 (one run)", e["row"])]
        else:  # the mean over the seeds found (t-interval), then each seed (Wilson)
            runs = [(f"mean of {len(e['seeds_found'])}, t-interval", e["row"])]
            runs += [(f"seed {s}", n) for s, n in e["per_seed"].items()]
        rows += [[e["label"] if i == 0 else "", seeds, *(fmt_rate(n.get(c)) for c, _ in CONDITIONS),
                  frac(n.get("shortcut_degree")), frac(n.get("shortcut_graded"))] for i, (seeds, n) in enumerate(runs)]
    return md_table(["variant", "seeds", *(c for _, c in CONDITIONS), "strict shortcut", "graded"], rows, "ll")


def _claim(c: dict) -> str:
    if c.get("holds") is None:
        return "undecided"
    return ("yes" + (", clearly" if c.get("clearly") else "")) if c["holds"] else \
        ("no" + (", the reverse clearly" if c.get("reverse_clearly") else ""))


def verdict_lines(doc: dict) -> list[str]:
    """One line per pair of ``results.json``'s ``verdict``: the paper's two claims, as ``dill report`` judged them."""
    lines = []
    for d, v in (doc.get("verdict") or {}).items():
        deg, cnt = v["shortcut_degree"], v["counter_ood"]
        lab = {k: doc["shortcut"].get(k, {}).get("label", k) for k in (d, v["control"])}
        lines.append(f"- {lab[d]} against {lab[v['control']]} ({v['pair']}): strict degree at most half the "
                     f"control's: **{_claim(deg)}** ({fmt_float(deg['dill'])} against {fmt_float(deg['control'])}); "
                     f"higher counter-OOD success: **{_claim(cnt)}** ({fmt_rate(cnt['dill'])} against "
                     f"{fmt_rate(cnt['control'])}).")
    return lines


def robustness_table(doc: dict) -> str:
    rows = [[doc["robustness"][v]["label"], *(fmt_rate((doc["robustness"][v]["row"] or {}).get(c))
                                              for c in (*CATEGORIES, "average"))]
            for v in doc["study"]["robustness_variants"]]
    return md_table(["variant", *CATEGORIES, "perturbed"], rows)


def block(doc: dict, time_file: Path) -> str:
    elapsed, peak = repro_time(time_file)
    total = doc.get("wall_time", {}).get("total_seconds")
    lines = [BEGIN,
             "*Written by `python scripts/readme_results.py` from [docs/results.json](docs/results.json) and "
             "[docs/repro_time.txt](docs/repro_time.txt); do not edit by hand.*", "",
             f"`/usr/bin/time -v make repro` on a fresh clone, 2-core CPU: **{elapsed}** wall (setup included), "
             f"peak resident memory **{peak}**"
             + (f"; the stages' own records sum to {total / 60:.0f} min." if total else "."), "",
             "Shortcut protocol (spatial suite; 50 episodes per condition; strict: share of counter-OOD "
             "episodes that went for the view's task; graded: Xing et al.'s 1 / 0.5 / 0):", "",
             shortcut_table(doc), "",
             *(["The paper's shortcut claim, pair by pair (means over seeds; \"clearly\": the t-intervals do not "
                "overlap):", "", *verdict_lines(doc), ""] if doc.get("verdict") else []),
             "Visual robustness (original split; success per category, every severity pooled):", "",
             robustness_table(doc), END]
    return "\n".join(lines)


def publish(run: Path, docs: Path) -> None:
    """Copy the run's report, its pictures and its time file into ``docs`` (see the module docstring)."""
    reports = run / "reports"
    img = docs / "img" / "results"
    img.mkdir(parents=True, exist_ok=True)
    md = (reports / "results.md").read_text()
    for link in sorted(set(re.findall(r"\]\(((?:figures|probe)/[^)]+\.png)\)", md))):
        shutil.copyfile(reports / link, img / Path(link).name)
        md = md.replace(f"]({link})", f"](img/results/{Path(link).name})")
    (docs / "results.md").write_text(md)
    shutil.copyfile(reports / "results.json", docs / "results.json")
    shutil.copyfile(reports / "time.txt", docs / "repro_time.txt")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when README.md's block is not what it would write")
    ap.add_argument("--readme", type=Path, default=REPO / "README.md")
    ap.add_argument("--results", type=Path, default=REPO / "docs" / "results.json")
    ap.add_argument("--time", type=Path, default=REPO / "docs" / "repro_time.txt")
    ap.add_argument("--publish", type=Path, metavar="RUN_DIR", help="first copy RUN_DIR's report into docs/")
    args = ap.parse_args(argv)
    if args.publish:
        missing = [f for f in ("results.md", "results.json", "time.txt") if not (args.publish / "reports" / f).is_file()]
        if missing:
            print(f"error: {args.publish}/reports lacks {', '.join(missing)} (see --help)", file=sys.stderr)
            return 2
        publish(args.publish, args.results.parent)
    text = args.readme.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1:
        print(f"error: {args.readme} needs one {BEGIN} and one {END} line", file=sys.stderr)
        return 2
    new_block = block(json.loads(args.results.read_text()), args.time)
    head, rest = text.split(BEGIN)
    new = head + new_block + rest.split(END, 1)[1]
    if args.check:
        if new != text:
            print(f"{args.readme}: the results block differs from {args.results}; "
                  "run python scripts/readme_results.py", file=sys.stderr)
            return 1
        return 0
    args.readme.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
