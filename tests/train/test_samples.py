"""Frames -> training samples, the on-disk buffer, and the collection policy's switches."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from topovln import keys
from topovln.envs.plan_follow import EXPERT_K, EXPERT_SUBGOAL, TASK_KIND, TASK_SCENE
from topovln.modules.controller import HighLevelController
from topovln.train.collection import (
    IdleWhileExpertActs,
    build_collection_policy,
    make_collector,
    worker_scenes,
)
from topovln.train.panoramas import PanoramaTable
from topovln.train.samples import (
    TRAJ_IDS,
    aggregate,
    frames_to_samples,
    make_buffer,
    repeats,
    sample_inputs,
)

H, W, KMAX, SCALE = 4, 24, 5, 15.0


def frames(subgoal: list[int], phi: list[int]) -> TensorDict:
    """Frames [2, n/2] whose plan node j has every channel = (10 * env + j) / 255."""
    n = len(subgoal)
    node = torch.arange(KMAX, dtype=torch.float32)
    env = torch.arange(n, dtype=torch.float32)[:, None]
    value = ((10 * env + node) / 255.0)[:, :, None, None, None]
    rgb = torch.randint(0, 256, (n, H, W, 3), generator=torch.Generator().manual_seed(0))
    td = TensorDict(
        {
            keys.PLAN_PANO: value.expand(n, KMAX, H, W, 4).clone(),
            keys.OBS_RGB: rgb.to(torch.uint8),
            keys.OBS_DEPTH: torch.full((n, H, W, 1), 3.0),
            keys.EXPERT_PHI: torch.tensor(phi),
            keys.EXPERT_RHO: torch.linspace(0, 1, n),
            EXPERT_SUBGOAL: torch.tensor(subgoal),
            TASK_KIND: torch.ones(n, 1, dtype=torch.int64),
            TASK_SCENE: torch.full((n, 1), 7),
            keys.STATE_POSITION: torch.arange(2 * n, dtype=torch.float32).reshape(n, 2),
            TRAJ_IDS: torch.zeros(n, dtype=torch.int64),
        },
        batch_size=[n],
    )
    return td.reshape(2, n // 2)


@pytest.fixture
def table(tmp_path):
    return PanoramaTable(tmp_path / "panoramas")


def test_samples_hold_the_triple_the_labels_refer_to(table):
    s = frames_to_samples(frames([1, 3, 2, 4], [5, -1, 7, 9]), SCALE, iteration=2, panoramas=table)
    assert len(s) == 3  # the finished-plan frame (phi = -1) has no label
    assert len(table) == 6  # six distinct plan panoramas, stored once each
    o_prev, o_curr, o_k, phi, rho = sample_inputs(table.resolve(s))
    # Frames 0, 2, 3 (envs 0, 2, 3) with subgoals 1, 2, 4: o_prev = node k - 1, o_k = node k.
    expected_prev = torch.tensor([0, 20 + 1, 30 + 3]) / 255.0
    expected_k = torch.tensor([1, 20 + 2, 30 + 4]) / 255.0
    torch.testing.assert_close(o_prev[:, 0, 0, 0], expected_prev, atol=1e-3, rtol=0)
    torch.testing.assert_close(o_k[:, 0, 0, 0], expected_k, atol=1e-3, rtol=0)
    assert o_k.shape == (3, H, W, 4)
    assert phi.tolist() == [5, 7, 9]
    torch.testing.assert_close(rho, torch.linspace(0, 1, 4)[[0, 2, 3]])
    assert s["iteration"].tolist() == [2, 2, 2] and s["scene"].tolist() == [7, 7, 7]
    # RGB is stored exactly, depth as float16 already scaled.
    src = frames([1, 3, 2, 4], [5, -1, 7, 9]).reshape(-1)
    assert torch.equal(s["o_curr", "rgb"], src[keys.OBS_RGB][[0, 2, 3]])
    torch.testing.assert_close(
        o_curr[..., 3], torch.full((3, H, W), 3.0 / SCALE), atol=1e-3, rtol=0
    )


def test_a_plan_panorama_is_stored_once_for_all_its_samples(table):
    td = frames([1, 2, 3, 4], [1, 2, 3, 4])
    td[keys.PLAN_PANO] = td[keys.PLAN_PANO][:1, :1].expand_as(td[keys.PLAN_PANO]).clone()
    s = frames_to_samples(td, SCALE, 0, table)  # one plan (nodes 0-4) in every env
    assert len(table) == 5
    assert s["o_prev_row"].tolist() == [0, 1, 2, 3] and s["o_k_row"].tolist() == [1, 2, 3, 4]
    again = frames_to_samples(td, SCALE, 1, table)  # a later batch over the same plan
    assert len(table) == 5 and torch.equal(again["o_k_row"], s["o_k_row"])
    assert s["o_curr"].batch_size == (4,)


def test_the_panorama_table_reopens_grows_and_checks_its_rows(tmp_path):
    def panos(values: list[int]) -> TensorDict:
        v = torch.tensor(values)[:, None, None, None]
        return TensorDict(
            rgb=v.expand(len(values), H, W, 3).to(torch.uint8),
            depth=(v.expand(len(values), H, W, 1) / 7).to(torch.float16),
            batch_size=[len(values)],
        )

    table = PanoramaTable(tmp_path / "t", chunk_rows=2)  # chunks of two rows: three of them
    assert table.add(panos([5, 6, 5, 7, 8])).tolist() == [0, 1, 0, 2, 3]
    reopened = PanoramaTable(tmp_path / "t")
    assert len(reopened) == 4 and reopened.chunk_rows == 2
    assert reopened.add(panos([8, 9])).tolist() == [3, 4]
    got = reopened.get(torch.tensor([[4, 0], [2, 3]]))
    assert got.batch_size == (2, 2)
    assert got["rgb"][:, :, 0, 0, 0].tolist() == [[9, 5], [7, 8]]
    assert torch.equal(got["depth"][0, 0], panos([9])["depth"][0])
    with pytest.raises(IndexError, match="rows 0..5 asked, the table holds 5"):
        reopened.get(torch.tensor([0, 5]))
    with pytest.raises(ValueError, match="expected a TensorDict"):
        reopened.add(TensorDict(rgb=torch.zeros(1, H, W, 3), batch_size=[1]))
    (tmp_path / "t" / "rows.json").write_text("{}")
    with pytest.raises(ValueError, match="rows.json: not a panorama table"):
        PanoramaTable(tmp_path / "t")


def test_repeated_states_are_dropped(table):
    td = frames(subgoal=[1, 1, 1, 2, 2, 2], phi=[1, 2, 3, 4, 5, 6])  # [2, 3]: time last
    td[keys.STATE_POSITION][0, 1] = td[keys.STATE_POSITION][0, 0]  # a turn: repeat
    td[keys.STATE_POSITION][1, 1] = td[keys.STATE_POSITION][1, 0]
    td[EXPERT_SUBGOAL][1, 1] = 3  # ...but k changed: a new sample
    td[keys.STATE_POSITION][0, 2] = td[keys.STATE_POSITION][0, 1]
    td[TRAJ_IDS][0, 2] = 1  # ...but a new episode: a new sample
    assert repeats(td).tolist() == [[False, True, False], [False, False, False]]
    assert frames_to_samples(td, SCALE, 0, table)["phi"].tolist() == [1, 3, 4, 5, 6]


def test_buffer_survives_dump_and_load_and_overwrites_the_oldest(tmp_path, table):
    samples = frames_to_samples(frames([1, 2, 3, 4], [1, 2, 3, 4]), SCALE, 0, table)
    buffer = make_buffer(tmp_path / "buffer", max_size=6, batch_size=2, transform=table.resolve)
    buffer.extend(samples)
    buffer.dumps(tmp_path / "buffer")
    again = make_buffer(tmp_path / "buffer", max_size=6, batch_size=2, transform=table.resolve)
    again.loads(tmp_path / "buffer")
    assert len(again) == 4 and torch.equal(again.storage[:4]["phi"], samples["phi"])
    drawn = again.sample()  # whole samples: the plan panoramas looked up
    o_prev, _, o_k, phi, _ = sample_inputs(drawn)
    whole = sample_inputs(table.resolve(samples))
    for i, p in enumerate(phi.tolist()):
        j = samples["phi"].tolist().index(p)
        assert torch.equal(o_prev[i], whole[0][j]) and torch.equal(o_k[i], whole[2][j])
    again.extend(frames_to_samples(frames([1, 1, 1, 1], [9, 9, 9, 9]), SCALE, 1, table))
    assert len(again) == 6
    assert again.storage[:6]["phi"].tolist() == [9, 9, 3, 4, 9, 9]
    with pytest.raises(ValueError, match="max_size=0"):
        make_buffer(tmp_path / "x", 0, 2)


def test_collection_policy_switches_ship_as_weights(tiny_dagger):
    cfg = tiny_dagger.controller
    policy, mixing, localisation = build_collection_policy(cfg, HighLevelController(cfg).eval(), 0)
    weights = TensorDict.from_module(policy).flatten_keys(".")
    names = [k.rsplit(".", 1)[-1] for k in weights.keys()]
    assert "beta" in names and "enabled" in names
    module = policy[-1].module
    k, expert_k = torch.tensor([[1], [2]]), torch.tensor([[3], [3]])
    assert module(k, expert_k).squeeze(-1).tolist() == [3, 3]
    localisation.set_enabled(False)
    assert module(k, expert_k).squeeze(-1).tolist() == [1, 2]
    assert EXPERT_K in policy.in_keys


def test_the_offline_stage_collects_its_samples_without_evaluating_c_high(
    tiny_dagger, tmp_path, monkeypatch
):
    cfg, calls = tiny_dagger, []

    def collect(name: str) -> TensorDict:
        c_high = HighLevelController(cfg.controller).eval()
        c_high.register_forward_hook(lambda *args: calls.append(name))
        policy, _, _ = build_collection_policy(cfg.controller, c_high, seed=3)  # beta 1
        collector = make_collector(cfg, policy, [5])
        try:
            batch = next(iter(collector))
        finally:
            collector.shutdown()
        return frames_to_samples(batch, SCALE, 0, PanoramaTable(tmp_path / name))

    idle = collect("idle")
    monkeypatch.setattr(IdleWhileExpertActs, "expert_only", lambda self: False)
    busy = collect("busy")
    assert "idle" not in calls and "busy" in calls and len(idle) > 0
    for key in ("phi", "rho", ("o_curr", "rgb"), "o_prev_row", "o_k_row", "subgoal"):
        assert torch.equal(idle[key], busy[key]), key


def test_houses_are_dealt_round_robin(tiny_dagger):
    from dataclasses import replace

    cfg = replace(
        tiny_dagger, train_scenes=(0, 1, 2, 3, 4), workers=2, envs_per_worker=3, frames_per_batch=40
    )
    assert worker_scenes(cfg, 0) == (0, 2, 4) and worker_scenes(cfg, 1) == (1, 3, 0)


def id_samples(start: int, n: int, iteration: int) -> TensorDict:
    return TensorDict(
        id=torch.arange(start, start + n),
        iteration=torch.full((n,), iteration),
        batch_size=[n],
    )


def test_aggregation_keeps_every_iterations_share(tmp_path):
    # 100 offline samples, then four iterations of 30, into 50 slots.
    buffer = make_buffer(tmp_path / "buffer", max_size=50, batch_size=10)
    rng, offered = np.random.default_rng(0), 0
    sizes = [100, 30, 30, 30, 30]
    for it, n in enumerate(sizes):
        for part in range(0, n, 7):  # in collector-sized pieces
            chunk = id_samples(offered, min(7, n - part), it)
            offered = aggregate(buffer, chunk, 50, offered, rng)
    assert offered == sum(sizes) and len(buffer) == 50
    held = buffer.storage[:50]
    assert len(set(held["id"].tolist())) == 50  # no sample twice
    counts = torch.bincount(held["iteration"], minlength=5)
    assert (counts > 0).all(), counts  # the offline expert data included
    # Every iteration is still sampled after the last one.
    drawn = torch.cat([buffer.sample()["iteration"] for _ in range(20)])
    assert set(drawn.tolist()) == set(range(5))


def test_aggregation_appends_while_there_is_room_and_repeats_with_its_seed(tmp_path):
    def fill(path):
        buffer = make_buffer(path, max_size=8, batch_size=2)
        offered = aggregate(buffer, id_samples(0, 5, 0), 8, 0, np.random.default_rng(3))
        assert buffer.storage[:5]["id"].tolist() == [0, 1, 2, 3, 4]
        aggregate(buffer, id_samples(5, 20, 1), 8, offered, np.random.default_rng(3))
        return buffer.storage[:8]["id"].tolist()

    first = fill(tmp_path / "a")
    assert first == fill(tmp_path / "b") and len(set(first)) == 8
    assert all(i >= 5 for i in first[5:])  # slots 5..7 filled by the second call
