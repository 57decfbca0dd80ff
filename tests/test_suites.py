"""The benchmark suites as objects: one ``Suite`` base whose task-table code both suites share, one
registered instance per suite (no simulator is started here)."""

from __future__ import annotations

import pickle
from dataclasses import dataclass

import pytest

from dill_cli import names
from dill_cli.sim.suites import FAMILIES, SUITES, Suite, get_suite
from dill_cli.sim.suites import colour, spatial
from dill_cli.sim.suites.base import SuiteScene, SuiteTaskSource

#: the base's task-table code, which no suite may replace with its own copy
TABLE = ("__init__", "task", "task_by_name", "task_for_instruction", "groups", "group_of", "paired_task", "camera",
         "source_name", "make_source")
#: the base's live-scene code (SuiteScene), likewise
SCENE = ("set_task", "reset", "step", "outcome", "executed_task", "success")


@pytest.mark.parametrize("name", list(SUITES))
def test_get_suite_returns_the_same_registered_object_every_call(name):
    suite = get_suite(name)
    assert isinstance(suite, Suite) and type(suite) is not Suite
    assert get_suite(name) is suite and get_suite(suite) is suite  # a Suite passes through
    assert suite.name == name and suite.family == FAMILIES[name]
    assert suite.module.SUITE is suite
    assert pickle.loads(pickle.dumps(suite)) is suite  # a suite sent to a worker is that worker's own instance


def test_an_unknown_suite_is_refused():
    with pytest.raises(ValueError, match="unknown suite 'libero'"):
        get_suite("libero")


def test_both_suites_share_the_base_task_table_code():
    suites = [get_suite(n) for n in SUITES]
    assert {type(s) for s in suites} == {colour.ColourSuite, spatial.SpatialSuite}
    for s in suites:
        for attr in TABLE:
            assert getattr(type(s), attr) is getattr(Suite, attr), f"{type(s).__name__} has its own {attr}"
        # the suite modules' table names are the instance's, not copies
        module = s.module
        assert module.SUITE_TASKS is s.tasks and module.TASKS == s.task_names
        assert (module.TASK_L, module.TASK_R) == (s.task_l, s.task_r) == (names.TASK_GROUPS["L"], names.TASK_GROUPS["R"])
        for fn in ("task_by_name", "paired_task", "make_env", "make_expert", "make_source"):
            assert getattr(module, fn) == getattr(s, fn)
        assert module.suite_camera == s.camera
        # the table itself
        assert [t.index for t in s.tasks] == list(range(names.SUITE_TASK_COUNT))
        assert s.groups == names.TASK_GROUPS
        for t in s.tasks:
            assert s.task(t.index) is t and s.task(t.name) is t and s.task_by_name(t.name) is t
            assert s.task_for_instruction(t.instruction) == t.index
            p = s.paired_task(t.index)
            assert s.paired_task(p) == t.index and s.group_of(p) != s.group_of(t.index)
            assert s.source_name(t.index) == f"{s.family}/{t.name}"
            assert t.verb in s.max_steps
        with pytest.raises(ValueError, match=f"unknown {s.family} task"):
            s.task_by_name("no_such_task")
        with pytest.raises(ValueError, match=f"not an instruction of the {s.name} suite"):
            s.task_for_instruction("dance")
        cam = s.camera(25.0)
        assert (cam.azimuth, cam.elevation, cam.fovy, cam.target) == (25.0, s.camera_elevation, s.camera_fovy,
                                                                      s.camera_target)
        source = s.make_source(s.tasks[3].name)  # no scene is built until an episode runs
        assert isinstance(source, SuiteTaskSource) and source.suite is s and source.scene_key == s.family
        assert source.max_steps == s.max_steps[s.tasks[3].verb]


def test_both_suites_scenes_share_the_base_scene_code():
    for env_cls in (colour.SuiteEnv, spatial.SpatialEnv):
        assert issubclass(env_cls, SuiteScene)
        for attr in SCENE:
            assert attr not in vars(env_cls), f"{env_cls.__name__} has its own {attr}"
    assert colour.SuiteEnv.suite is get_suite("colour") and spatial.SpatialEnv.suite is get_suite("spatial")


def test_the_base_checks_a_task_table():
    @dataclass(frozen=True)
    class T:
        index: int
        name: str
        verb: str = "go"
        instruction: str = ""

    class Toy(Suite):
        name, family = "toy", "toy"

    tasks = [T(i, f"t{i}", instruction=f"do {i}") for i in range(10)]
    assert Toy(tasks).task_for_instruction("do 7") == 7
    with pytest.raises(ValueError, match="indices"):
        Toy(tasks[1:] + tasks[:1])
    with pytest.raises(ValueError, match="unique"):
        Toy([T(i, "same", instruction=f"do {i}") for i in range(10)])
    with pytest.raises(ValueError, match="Task-L and Task-R"):
        Toy(tasks[:8])
