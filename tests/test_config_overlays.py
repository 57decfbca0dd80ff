"""Profiles as overlays of params.yaml (``base:`` on the first key, then only the differences), the
loader's deep merge, and the profiles in configs/ themselves."""

from __future__ import annotations

from pathlib import Path

import pytest

from dill_cli.config import SECTIONS, load_section, merge_params, read_params, to_dict
from dill_cli.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
PROFILES = ["configs/smoke.yaml", "configs/quick.yaml", "configs/paper.yaml"]


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _one_line_error(params: Path, section: str = "collect") -> str:
    with pytest.raises(ConfigError) as e:
        load_section(section, params)
    assert "\n" not in str(e.value)
    return str(e.value)


def test_merge_mappings_key_by_key_lists_and_scalars_replace():
    base = {"a": {"x": 1, "y": [1, 2], "z": {"deep": 1, "kept": 2}}, "b": 5}
    over = {"a": {"y": [3], "z": {"deep": 9}, "new": None}, "b": {"now": "a mapping"}}
    assert merge_params(base, over) == {"a": {"x": 1, "y": [3], "z": {"deep": 9, "kept": 2}, "new": None},
                                        "b": {"now": "a mapping"}}
    assert base == {"a": {"x": 1, "y": [1, 2], "z": {"deep": 1, "kept": 2}}, "b": 5}  # left as it was


def test_overlay_resolves_over_its_base(tmp_path):
    base = _write(tmp_path / "params.yaml", (REPO / "params.yaml").read_text())
    over = _write(tmp_path / "profiles" / "mine.yaml",
                  "base: ../params.yaml  # relative to this file's directory\n"
                  "collect:\n  resolution: 32\n  source: {azimuths: [0, 90]}\n"
                  "finetune:\n  per_split: {original: {steps: 5}}\n")
    got, want = load_section("collect", over), load_section("collect", base)
    assert got.resolution == 32 and got.source.azimuths == [0.0, 90.0]  # a list replaces the base's
    assert got.source.tasks == want.source.tasks and got.suite == want.suite  # the rest is the base's
    fin = load_section("finetune", over)
    assert fin.per_split["original"] == {"init": "pretrain", "steps": 5}  # merged key by key into the base's
    assert fin.per_split["colour_view"] == load_section("finetune", base).per_split["colour_view"]
    # !replace: the overlay's mapping replaces the base's instead of merging into it
    _write(over, "base: ../params.yaml\nfinetune:\n  per_split: !replace {original: {steps: 5}}\n")
    assert load_section("finetune", over).per_split == {"original": {"steps": 5}}
    _write(over, "base: ../params.yaml\nfinetune:\n  per_split: !replace [1]\n")
    assert "!replace marks a mapping" in _one_line_error(over, "finetune")


def test_overlay_chain(tmp_path):
    _write(tmp_path / "params.yaml", (REPO / "params.yaml").read_text())
    _write(tmp_path / "a" / "first.yaml", "base: ../params.yaml\ncollect: {resolution: 32, workers: 1}\n")
    second = _write(tmp_path / "b" / "second.yaml", "base: ../a/first.yaml\ncollect: {resolution: 48}\n")
    cfg = load_section("collect", second)
    assert (cfg.resolution, cfg.workers, cfg.out_dir) == (48, 1, "data")
    assert "base" not in read_params(second)


def test_missing_base_is_one_error(tmp_path):
    over = _write(tmp_path / "mine.yaml", "base: nowhere/params.yaml\ncollect: {resolution: 32}\n")
    msg = _one_line_error(over)
    assert "base file not found" in msg and str(over) in msg and "nowhere/params.yaml" in msg
    _write(over, "base: [params.yaml]\ncollect: {resolution: 32}\n")
    assert "'base' must be the path of the params file" in _one_line_error(over)
    _write(over, "collect: {resolution: 32}\nbase: ../params.yaml\n")
    assert "'base' must be the first key" in _one_line_error(over)


def test_base_cycle_is_one_error(tmp_path):
    _write(tmp_path / "a.yaml", "base: b.yaml\ncollect: {resolution: 32}\n")
    _write(tmp_path / "b.yaml", "base: ./a.yaml\ncollect: {workers: 1}\n")
    msg = _one_line_error(tmp_path / "a.yaml")
    assert "loops back" in msg and "a.yaml" in msg and "b.yaml" in msg
    _write(tmp_path / "self.yaml", "base: self.yaml\n")
    assert "loops back" in _one_line_error(tmp_path / "self.yaml")


def test_unknown_keys_in_an_overlay_are_errors(tmp_path):
    _write(tmp_path / "params.yaml", (REPO / "params.yaml").read_text())
    over = _write(tmp_path / "mine.yaml", "base: params.yaml\ncollect: {resolutoin: 32}\n")
    assert "unknown parameter 'collect.resolutoin'" in _one_line_error(over)
    _write(over, "base: params.yaml\ncollect: {source: {azimuth: [0]}}\n")
    assert "unknown parameter 'collect.source.azimuth'" in _one_line_error(over)
    _write(over, "base: params.yaml\nnosection: {x: 1}\n")
    assert "unknown parameter section 'nosection'" in _one_line_error(over)
    _write(over, "base: params.yaml\ncollect: {resolution: big}\n")
    assert "expected an integer" in _one_line_error(over)


@pytest.mark.parametrize("profile", PROFILES)
def test_profiles_are_overlays_of_params_holding_only_their_differences(profile):
    """Each profile names params.yaml as its base on its first key, and every value it sets differs from
    params.yaml's (a key written again with the same value is a copy that drifts)."""
    from dill_cli.config.loader import _Replace, _read_yaml  # the file as written, !replace marks kept

    assert (REPO / profile).read_text().startswith("base: ../params.yaml"), f"{profile}: base: ../params.yaml first"
    overlay, params = _read_yaml(REPO / profile), read_params(REPO / "params.yaml")
    overlay.pop("base")
    same = []

    def walk(over, base, path):
        for key, value in over.items():
            here = f"{path}.{key}" if path else key
            if isinstance(value, _Replace) or not isinstance(base, dict) or key not in base:
                continue
            if isinstance(value, dict) and isinstance(base[key], dict):
                walk(value, base[key], here)
            elif value == base[key]:
                same.append(here)

    walk(overlay, params, "")
    assert not same, f"{profile} repeats params.yaml's values of {same}"


@pytest.mark.parametrize("profile", ["params.yaml", *PROFILES])
def test_every_profile_resolves_every_section(profile):
    for section in SECTIONS:
        assert to_dict(load_section(section, REPO / profile))


def test_sections_keep_the_params_order():
    """Each section module registers its section when dill_cli.config imports it: in the params.yaml order."""
    assert list(SECTIONS) == ["collect", "augment", "pretrain_encoder", "probe", "evaluate", "policy",
                              "pretrain_policy", "finetune", "study", "report"]


@pytest.mark.parametrize("profile", ["configs/quick.yaml", "configs/paper.yaml"])
def test_resolve_params_writes_the_full_file_dvc_reads(profile, tmp_path):
    """scripts/resolve_params.py: the profile resolved to a full params file (make quick's params.yaml), one
    line and exit 2 for a missing file."""
    import subprocess
    import sys

    import yaml

    repo = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "scripts/resolve_params.py", profile], cwd=repo, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    full = yaml.safe_load(r.stdout)
    assert "base" not in full and full == read_params(repo / profile)
    (tmp_path / "params.yaml").write_text(r.stdout)
    for section in SECTIONS:
        assert to_dict(load_section(section, tmp_path / "params.yaml")) == to_dict(load_section(section, repo / profile))
    r = subprocess.run([sys.executable, "scripts/resolve_params.py", str(tmp_path / "nope.yaml")], cwd=repo,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not found" in r.stderr
