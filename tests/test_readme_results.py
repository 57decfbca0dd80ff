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
