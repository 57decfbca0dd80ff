import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from dill_cli.config import CollectConfig, load_section
from dill_cli.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_default_params_load():
    cfg = load_section("collect", REPO / "params.yaml")
    assert isinstance(cfg, CollectConfig) and cfg.resolution == 64 and len(cfg.source.tasks) >= 6


def test_overrides_are_typed(tmp_path):
    cfg = load_section("collect", REPO / "params.yaml",
                       ["collect.resolution=32", "collect.source.azimuths=[0, 90]", "collect.source.elevation=20"])
    assert cfg.resolution == 32 and cfg.source.azimuths == [0.0, 90.0] and cfg.source.elevation == 20.0


@pytest.mark.parametrize("override, message", [
    ("collect.resolutoin=32", "unknown parameter 'collect.resolutoin'"),
    ("collect.resolution=big", "expected an integer"),
    ("collect.resolution=8", "must be >= 16"),
    ("collect.source.tasks=PickCube", "expected a list"),
    ("collect.confounded.left_range=[30, 10]", "low <= high"),
    ("nosection.x=1", "unknown parameter section 'nosection'"),
    ("collect.resolution.x=1", "is not a section"),
    ("justakey", "expects key=value"),
])
def test_bad_overrides(override, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_section("collect", REPO / "params.yaml", [override])


def _dill(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "dill_cli.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args, needle", [
    (["collect", "--set", "collect.bogus=1"], "unknown parameter 'collect.bogus'"),
    (["collect", "--set", "collect.workers=two"], "expected an integer"),
    (["collect", "--split", "everything"], "unknown split 'everything'"),
    (["collect", "--params", "missing.yaml"], "params file not found"),
    (["collect", "--no-such-flag"], "No such option"),
    (["collect", "--set", "policy.backbone=resnet"], "policy backbone must be one of"),
    (["collect", "--set", "pretrain_encoder.model.channels=0"], "'pretrain_encoder.model.channels': must be >= 1"),
])
def test_cli_errors_are_one_line_exit_2(args, needle):
    r = _dill(*args)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


@pytest.mark.sim
def test_bad_source_task_is_one_line(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text((REPO / "params.yaml").read_text())
    r = _dill("collect", "--split", "source", "--params", str(params),
              "--set", "collect.source.tasks=[maniskill/NoSuchTask-v9]", "--set", f"collect.out_dir={tmp_path}")
    assert r.returncode == 2 and "unknown maniskill task 'NoSuchTask-v9'" in r.stderr
    assert "Traceback" not in r.stderr and not list(tmp_path.glob("*.h5"))


def test_help_lists_stages():
    r = _dill("--help")
    assert r.returncode == 0 and "collect" in r.stdout


@pytest.mark.parametrize("params", ["params.yaml", "configs/smoke.yaml", "configs/paper.yaml", "configs/quick.yaml"])
def test_source_augmentation_is_a_pretraining_parameter(params):
    """SA augments the source collection only: pretrain_policy has sa_*, finetune rejects them
    (a value there would do nothing but invalidate the finetune stages)."""
    pre = load_section("pretrain_policy", REPO / params)
    fin = load_section("finetune", REPO / params)
    assert pre.sa_conditions >= 1 and not hasattr(fin, "sa_conditions")
    for key in ("sa_conditions=2", "sa_max_parts=1", "sa_transforms=[blur]"):
        with pytest.raises(ConfigError, match=f"unknown parameter 'finetune.{key.split('=')[0]}'"):
            load_section("finetune", REPO / params, [f"finetune.{key}"])
    with pytest.raises(ConfigError, match="pretrain_policy.sa_conditions"):
        load_section("pretrain_policy", REPO / params, ["pretrain_policy.sa_conditions=0"])


# --- values that two sections must share ---------------------------------------------------------

@pytest.mark.parametrize("params", ["params.yaml", "configs/smoke.yaml", "configs/paper.yaml", "configs/quick.yaml"])
def test_every_profile_loads_every_section(params):
    """Each shipped profile passes the cross-section checks, whichever section a stage reads."""
    from dill_cli.config import SECTIONS

    for section in SECTIONS:
        load_section(section, REPO / params)


@pytest.mark.parametrize("override, first, second", [
    ("policy.d_z=8", "policy.d_z", "pretrain_encoder.model.d_z"),
    ("pretrain_encoder.model.d_z=8", "policy.d_z", "pretrain_encoder.model.d_z"),
    ("collect.confounded.left_range=[10, 20]", "collect.confounded.left_range", "evaluate.shortcut.left_range"),
    ("evaluate.shortcut.right_range=[50, 70]", "collect.confounded.right_range", "evaluate.shortcut.right_range"),
    ("evaluate.robustness.nominal_azimuth=30", "collect.original.azimuth", "evaluate.robustness.nominal_azimuth"),
    ("collect.original.azimuth=30", "collect.original.azimuth", "evaluate.robustness.nominal_azimuth"),
    ("collect.confounded.tasks=[0, 4]", "collect.confounded.tasks", "evaluate.shortcut.tasks"),
    ("evaluate.shortcut.tasks=[0, 1, 4]", "collect.confounded.tasks", "evaluate.shortcut.tasks"),
    ("collect.original.tasks=[0, 4]", "collect.original.tasks", "evaluate.robustness.tasks"),
    ("evaluate.robustness.tasks=[0, 4]", "collect.original.tasks", "evaluate.robustness.tasks"),
])
@pytest.mark.parametrize("section", ["collect", "policy", "report"])
def test_disagreeing_sections_are_one_error_naming_both_keys(override, first, second, section):
    """Checked at load whatever section is asked for: a stage never runs on a file whose sections disagree."""
    with pytest.raises(ConfigError) as e:
        load_section(section, REPO / "configs/smoke.yaml", [override])
    msg = str(e.value)
    assert "\n" not in msg and f"'{first}'" in msg and f"'{second}'" in msg and "must be equal" in msg


def test_agreeing_overrides_load():
    cfg = load_section("evaluate", REPO / "configs/smoke.yaml", [
        "policy.d_z=8", "pretrain_encoder.model.d_z=8",
        "collect.confounded.left_range=[10, 10]", "evaluate.shortcut.left_range=[10.0, 10.0]",
        "collect.original.azimuth=30", "evaluate.robustness.nominal_azimuth=30",
        "collect.confounded.tasks=[0, 4]", "evaluate.shortcut.tasks=[4, 0]",  # the same subset, cycled 4 first
        "collect.original.tasks=[0, 4]", "evaluate.robustness.tasks=[0, 4]",
    ])
    assert cfg.shortcut.tasks == [4, 0] and cfg.robustness.nominal_azimuth == 30
    # null is every task: the same as listing all ten
    load_section("collect", REPO / "configs/smoke.yaml", ["collect.confounded.tasks=[0,1,2,3,4,5,6,7,8,9]"])


def test_pairs_are_checked_only_when_both_sections_are_in_the_file(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("collect:\n  original:\n    azimuth: 30\npolicy:\n  d_z: 8\n")
    assert load_section("collect", params).original.azimuth == 30  # no evaluate section: nothing to agree with
    assert load_section("policy", params).d_z == 8  # no pretrain_encoder section
    with pytest.raises(ConfigError, match="evaluate.robustness.nominal_azimuth"):
        load_section("collect", params, ["evaluate.robustness.severities=[1.0]"])  # an override adds the section


def test_disagreement_on_the_command_line_is_one_line_exit_2():
    r = _dill("collect", "--params", "configs/smoke.yaml", "--set", "evaluate.shortcut.tasks=[0,4]")
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "'collect.confounded.tasks'" in lines[0] and "'evaluate.shortcut.tasks'" in lines[0]


# --- the model sections are the models' own configs -----------------------------------------------

@pytest.mark.parametrize("override, message", [
    ("policy.action_bins=1", "bad value for 'policy.action_bins': must be 0 (L1 regression) or >= 2 (a categorical head)"),
    ("policy.action_range=0", "bad value for 'policy.action_range': must be > 0"),
    ("policy.backbone=resnet", "policy backbone must be one of ('small', 'qwen2_5_vl'), got 'resnet'"),
    ("policy.chunk=0", "policy chunk must be >= 1, got 0"),
    ("policy.keypoints=-1", "policy proprio_dim, keypoints and action_blocks must be >= 0"),
    ("policy.qwen_dtype=int8", "policy qwen_dtype must be float32, bfloat16 or float16, got 'int8'"),
    ("policy.lora_targets=q_proj", "bad value for 'policy.lora_targets': expected a list, got 'q_proj'"),
    ("policy.use_lookahead=maybe", "bad value for 'policy.use_lookahead': expected true/false, got 'maybe'"),
    ("pretrain_encoder.model.backbone=resnet",
     "bad value for 'pretrain_encoder.model.backbone': must be one of ('conv', 'vjepa2')"),
    ("pretrain_encoder.model.tubelet=0", "bad value for 'pretrain_encoder.model.tubelet': must be >= 1"),
])
@pytest.mark.parametrize("section", ["policy", "pretrain_encoder"])
def test_bad_model_values_are_one_config_error(override, message, section):
    """The model configs check themselves on construction: a bad value fails at load, one line."""
    with pytest.raises(ConfigError) as e:
        load_section(section, REPO / "params.yaml", [override])
    assert str(e.value) == message


def test_model_sections_are_built_as_the_models_configs():
    from dill_cli.config import EncoderConfig, PolicyConfig

    policy = load_section("policy", REPO / "configs/smoke.yaml", ["policy.lora_targets=[q_proj, v_proj]"])
    assert type(policy) is PolicyConfig and policy.lora_targets == ("q_proj", "v_proj")
    encoder = load_section("pretrain_encoder", REPO / "configs/smoke.yaml").model
    assert type(encoder) is EncoderConfig and encoder.local_files_only  # the section's default, as before
    with pytest.raises(dataclasses.FrozenInstanceError):
        policy.d_z = 8  # type: ignore[misc]


def test_loss_weights_are_defined_once():
    """L_policy's weights are one dataclass: the policy training sections' own fields, the class that
    dill_cli.models.policy re-exports and policy_loss takes; its defaults are params.yaml's values."""
    from dill_cli.config import FinetuneConfig, LossWeights, PretrainPolicyConfig
    from dill_cli.models import policy

    assert policy.LossWeights is LossWeights
    names = [f.name for f in dataclasses.fields(LossWeights)]
    for cls, section in ((PretrainPolicyConfig, "pretrain_policy"), (FinetuneConfig, "finetune")):
        assert issubclass(cls, LossWeights)
        assert {f.name: f.default for f in dataclasses.fields(cls) if f.name in names} == \
               {f.name: f.default for f in dataclasses.fields(LossWeights)}
        weights = LossWeights.of(load_section(section, REPO / "params.yaml"))
        assert type(weights) is LossWeights and weights == LossWeights()  # the trainers' weights, as the defaults


# --- an explicit --set wins over finetune.per_split -------------------------------------------------

def test_explicit_set_wins_over_per_split():
    """params.yaml tunes the original split for per_split.original.steps (3000): an explicit
    --set finetune.steps=10 is what `dill finetune --split original` trains, not silently 3000."""
    params = REPO / "params.yaml"
    plain = load_section("finetune", params)
    assert plain.per_split["original"]["steps"] == 3000 != plain.steps
    assert plain.for_split("original").steps == 3000  # no --set: the split's own key, as before
    cfg = load_section("finetune", params, ["finetune.steps=10"])
    tuned = cfg.for_split("original")
    assert tuned.steps == 10 and tuned.init == "pretrain"  # --set wins; the split's other keys still apply
    assert tuned.for_split("original").steps == 10  # the trainer applies the split again: the same config
    assert cfg.for_split("confounded").steps == 10  # a split without per_split keys: as before
    # a per_split value given on the command line is itself explicit, and more specific
    assert load_section("finetune", params, ["finetune.steps=10", "finetune.per_split.original.steps=7"]) \
        .for_split("original").steps == 7
    assert load_section("finetune", params, ["finetune.per_split={original: {steps: 5}}"]).for_split("original").steps == 5
    assert load_section("finetune", params, ["finetune.init=scratch"]).for_split("original").init == "scratch"
    # the --set keys are no part of the config's data: the recorded config is the same either way
    from dill_cli.config import overridden, recorded_dict

    assert overridden(cfg) == {"steps"} and overridden(plain) == frozenset()
    assert recorded_dict(tuned) == recorded_dict(load_section("finetune", params, ["finetune.per_split={}",
                                                                                   "finetune.steps=10",
                                                                                   "finetune.init=pretrain"]))
