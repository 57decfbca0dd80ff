"""Pair mining structure (paper Appendix A.1) on a synthetic store."""

import numpy as np
import pytest

from dill_cli.data.store import EpisodeStore, EpisodeWriter
from dill_cli.transforms import TRANSFORM_TYPES
from dill_cli.data.pairs import FrameBank, Manifest, PairDataset, mine_pairs
from dill_cli.transforms.pairs import batch_indices, collate_pairs, split_holdout, window_span

CAMS = ("az000", "az045")


@pytest.fixture(scope="module")
def store(tmp_path_factory, request):
    from conftest import make_record

    path = tmp_path_factory.mktemp("pairs") / "source.h5"
    with EpisodeWriter(path) as w:
        for i in range(6):
            rec = make_record(seed=i, steps=12 + i, size=16, cameras=CAMS)
            rec.task_id = f"maniskill/Task{i % 3}"
            rec.simulator = "maniskill"
            w.append(rec)
    s = EpisodeStore(path)
    yield s
    s.close()


def _manifest(store, seed=0, **kw):
    args = dict(types=list(TRANSFORM_TYPES), episodes=list(range(len(store))), task_items=40, domain_items=40,
                chunk_len=4, frame_stride=1, cross_task_prob=0.5, seed=seed)
    args.update(kw)
    return mine_pairs(store, [list(CAMS)] * len(store), list(CAMS), **args)


def test_task_items_are_two_disjoint_windows_of_one_episode(store):
    m = _manifest(store)
    a = m.arrays
    span = window_span(4, 1)
    assert np.all(np.abs(a["task_start_a"] - a["task_start_b"]) >= span)
    for i in range(len(m)):
        steps = store.infos[a["task_ep"][i]].num_steps
        assert max(a["task_start_a"][i], a["task_start_b"][i]) + span <= steps
    assert np.all(a["task_eta_seed"][:, 0] != a["task_eta_seed"][:, 1])


def test_domain_items_structure(store):
    m = _manifest(store)
    a = m.arrays
    infos = store.infos
    for i in range(len(a["dom_ep_a"])):
        assert len(set(a["dom_types"][i])) == 4  # four distinct transform types, no replacement
        ea, eb = a["dom_ep_a"][i], a["dom_ep_b"][i]
        if a["dom_cross"][i]:
            assert infos[ea].task_id != infos[eb].task_id and infos[ea].simulator == infos[eb].simulator
        else:
            assert ea == eb and abs(int(a["dom_start_a"][i]) - int(a["dom_start_b"][i])) >= window_span(4, 1)
    assert 0 < a["dom_cross"].mean() < 1  # both kinds of source pair occur


def test_manifest_is_deterministic_and_round_trips(store, tmp_path):
    m1, m2, m3 = _manifest(store, seed=3), _manifest(store, seed=3), _manifest(store, seed=4)
    for k in m1.arrays:
        np.testing.assert_array_equal(m1.arrays[k], m2.arrays[k])
    assert any(not np.array_equal(m1.arrays[k], m3.arrays[k]) for k in m1.arrays)
    m1.save(tmp_path / "p.npz")
    back = Manifest.load(tmp_path / "p.npz")
    assert back.meta["types"] == m1.meta["types"]
    for k in m1.arrays:
        np.testing.assert_array_equal(back.arrays[k], m1.arrays[k])


def test_items_share_what_they_should(store):
    m = _manifest(store)
    ds = PairDataset(m, FrameBank([store], range(len(store))))
    task = ds.task_item(0)
    assert task.shape == (2, 2, 4, 16, 16, 3) and task.dtype == np.uint8
    e1, e2 = ds.task_conditions(0)
    assert e1 != e2  # the two conditions of a task pair differ ...
    # ... and each condition is applied to both windows: window b under eta_1 equals applying eta_1 to window b
    from dill_cli.transforms import apply

    a = m.arrays
    clip_b = ds.bank.chunk(int(a["task_ep"][0]), m.cameras[a["task_cam"][0]], int(a["task_start_b"][0]), 4, 1,
                           ds._views(int(a["task_ep"][0]), m.cameras[a["task_cam"][0]]))
    np.testing.assert_array_equal(task[1, 0], apply(e1, clip_b))
    dom_etas = ds.domain_conditions(0)
    assert len({e.types[0] for e in dom_etas}) == 4
    dom = ds.domain_item(0)
    assert dom.shape == (4, 2, 4, 16, 16, 3)
    np.testing.assert_array_equal(ds.domain_item(0), dom)  # pure


def _camera(eta, anchor):
    views = [p.param("camera") for p in eta.parts if p.type == "rendered_view"]
    return views[0] if views else anchor


def test_task_view_prob_puts_the_positive_at_another_camera(store):
    bank = FrameBank([store], range(len(store)))
    paper, xview = _manifest(store), _manifest(store)
    xview.meta["task_view_prob"] = 1.0
    ds0, ds1 = PairDataset(paper, bank), PairDataset(xview, bank)
    same0 = same1 = 0
    for i in range(len(paper)):
        anchor = paper.cameras[paper.arrays["task_cam"][i]]
        (a0, b0), (a1, b1) = ds0.task_conditions(i), ds1.task_conditions(i)
        assert a0 == a1  # the anchor's condition is the paper's
        same0 += _camera(a0, anchor) == _camera(b0, anchor)
        same1 += _camera(a1, anchor) == _camera(b1, anchor)
    assert same0 > len(paper) // 4  # the paper's pairs often share the camera ...
    assert same1 == 0  # ... these never do
    assert ds1.task_item(3).shape == ds0.task_item(3).shape


def test_collate_flattens(store):
    m = _manifest(store)
    ds = PairDataset(m, FrameBank([store], range(len(store))))
    batch = collate_pairs([ds[i] for i in range(3)])
    assert tuple(batch["task"].shape) == (6, 2, 4, 3, 16, 16)
    assert tuple(batch["domain"].shape) == (12, 2, 4, 3, 16, 16)
    # item 1's first task pair sits at row 2 after flattening [B, 2] -> [2B]
    np.testing.assert_array_equal(batch["task"][2].numpy().transpose(0, 1, 3, 4, 2), ds[1]["task"][0])


def test_batches_and_holdout_are_seeded():
    b = [batch_indices(100, 16, s, seed=1) for s in range(6)]
    assert all(len(x) == 16 for x in b) and len(set(np.concatenate(b[:6]).tolist())) == 96
    np.testing.assert_array_equal(batch_indices(100, 16, 7, seed=1), batch_indices(100, 16, 7, seed=1))
    assert not np.array_equal(batch_indices(100, 16, 7, seed=1), batch_indices(100, 16, 7, seed=2))
    train, hold = split_holdout(["a", "a", "a", "b", "b"], 1, seed=0)
    assert len(hold) == 2 and set(train) | set(hold) == set(range(5)) and not set(train) & set(hold)
