"""The README's results block is what scripts/readme_results.py writes from the committed default run."""
from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("readme_results", REPO / "scripts" / "readme_results.py")
readme_results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_results)


def test_readme_block_matches_the_committed_run():
    assert readme_results.main(["--check"]) == 0


def test_a_hand_edit_of_the_block_is_caught(tmp_path):
    text = (REPO / "README.md").read_text()
    head, rest = text.split(readme_results.BEGIN)
    body, tail = rest.split(readme_results.END, 1)
    assert "%" in body
    edited = tmp_path / "README.md"
    edited.write_text(head + readme_results.BEGIN + body.replace("%", " percent", 1) + readme_results.END + tail)
    assert readme_results.main(["--check", "--readme", str(edited)]) == 1
    assert readme_results.main(["--readme", str(edited)]) == 0  # rewriting restores it
    assert edited.read_text() == text


def test_a_readme_without_markers_is_refused(tmp_path, capsys):
    bare = tmp_path / "README.md"
    bare.write_text("# no block\n")
    assert readme_results.main(["--check", "--readme", str(bare)]) == 2
    assert "results:begin" in capsys.readouterr().err


def test_repro_time_reads_elapsed_and_peak(tmp_path):
    f = tmp_path / "time.txt"
    f.write_text("\tElapsed (wall clock) time (h:mm:ss or m:ss): 1:32:06\n"
                 "\tMaximum resident set size (kbytes): 1782580\n")
    assert readme_results.repro_time(f) == ("92 min", "1.70 GiB")


def test_the_block_shows_pipeline_rows_and_the_verdict():
    row = {"in_dist": {"rate": 0.8}, "shortcut_degree": {"rate": 0.6, "low": 0.5, "high": 0.7}}
    doc = {"study": {"variants": ["base"], "pipeline_variants": ["base_sa", "dill"]},
           "shortcut": {v: {"label": v, "seeds": None, "row": row} for v in ("base", "base_sa_pretrained", "dill_pretrained")},
           "verdict": {"dill_pretrained": {
               "control": "base_sa_pretrained", "pair": "the pipeline",
               "shortcut_degree": {"dill": 0.67, "control": 0.07, "holds": False, "clearly": False, "reverse_clearly": True},
               "counter_ood": {"dill": 0.0, "control": 0.0, "holds": None}}}}
    assert readme_results.shortcut_rows(doc) == ["base", "base_sa_pretrained", "dill_pretrained"]  # no dill row: absent
    [line] = readme_results.verdict_lines(doc)
    assert "**no, the reverse clearly** (0.67 against 0.07)" in line and "**undecided** (0% against 0%)" in line
    assert "dill_pretrained" in readme_results.shortcut_table(doc)
