"""dill_cli/names.py holds the name lists that params validation needs; the modules that keep
a richer table of the same names (a registry, a dict of settings) must list the same keys."""

from __future__ import annotations

import ast
from pathlib import Path

from dill_cli import names

REPO = Path(__file__).resolve().parents[1]


def test_transform_types_are_the_registry():
    from dill_cli.transforms import REGISTRY, TRANSFORM_TYPES

    assert TRANSFORM_TYPES == names.TRANSFORM_TYPES and tuple(REGISTRY) == names.TRANSFORM_TYPES


def test_variants_are_the_variant_table():
    from dill_cli.train.variants import SPLITS, VARIANTS

    assert tuple(VARIANTS) == names.VARIANTS and SPLITS == names.SPLITS


def test_texture_regions_are_the_simulators():
    from dill_cli.sim.robosuite.adapter import TEXTURE_REGIONS

    assert tuple(TEXTURE_REGIONS) == names.TEXTURE_REGIONS


def test_probe_and_robustness_names_are_the_owners():
    from dill_cli.eval.perturbations import NOISE_TYPES
    from dill_cli.models.encoders import BACKBONES
    from dill_cli.probe.final import IN_SIMULATOR_TYPES, LIGHTS, NOISES

    assert tuple(LIGHTS) == names.PROBE_LIGHTS and NOISES == names.PROBE_NOISES
    assert IN_SIMULATOR_TYPES == names.PROBE_IN_SIMULATOR_TYPES and set(IN_SIMULATOR_TYPES) <= set(names.TRANSFORM_TYPES)
    assert NOISE_TYPES == names.NOISE_TYPES and set(NOISE_TYPES) <= set(names.TRANSFORM_TYPES)
    assert set(names.PROBE_NOISES) - {"clean"} <= set(names.TRANSFORM_TYPES)
    assert BACKBONES == names.ENCODER_BACKBONES


def test_config_and_names_import_nothing_above_them():
    """config/ imports only the bottom modules and itself (no function-level imports either); names.py imports nothing."""
    config = sorted((REPO / "dill_cli" / "config").glob("*.py"))
    inside = {f"dill_cli.config.{p.stem}" for p in config}
    for path, allowed in [(p, {"dill_cli", "dill_cli.errors"} | inside) for p in config] + [(REPO / "dill_cli" / "names.py", set())]:
        tree = ast.parse(path.read_text())
        got = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("dill_cli")}
        got |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names if a.name.startswith("dill_cli")}
        assert got <= allowed, f"{path.relative_to(REPO)} imports {sorted(got - allowed)}"
    assert "from dill_cli import names" in (REPO / "dill_cli" / "config" / "loader.py").read_text()


def test_suite_names_are_the_suites():
    from dill_cli.sim.suites import FAMILIES, SUITES

    assert tuple(SUITES) == names.SUITE_NAMES and tuple(FAMILIES) == names.SUITE_NAMES
