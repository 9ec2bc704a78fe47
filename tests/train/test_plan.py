"""Epoch plans: disjoint, complete and balanced shares per (rank, worker); hold-out and subsets by key hash."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.train.conftest import SYNTHETIC_LAYOUT
from train.data import WindowSpec, plan_epoch
from train.index import TrajectoryRef, budgeted, fraction_of, in_fraction, is_validation, scan_datasets, stage_data

SPEC = WindowSpec(frames=3, pad_start=True, input_hw=(24, 32), pool="mean", coordinates="world", target_steps=1)


def _refs(n: int, shards: int) -> list[TrajectoryRef]:
    return [TrajectoryRef(f"s_real_{i:06d}", f"shard{i % shards}.tar", 20 + i % 7, 32, 24, 7.0, (0, 1, 0, 1))
            for i in range(n)]


def _windows(plan, rank: int, worker: int) -> set[tuple[str, int]]:
    return {(p.ref.key, int(t)) for p in plan.chunks[rank][worker] for t in p.ends}


@pytest.mark.parametrize("shards", [1, 3, 12])
def test_ranks_and_workers_get_disjoint_complete_balanced_shares(shards: int) -> None:
    refs = _refs(40, shards)
    plan = plan_epoch(refs, SPEC, epoch=3, seed=1, stride=1, shuffle=True, world_size=2, workers=2, batch_size=8,
                      drop_last=True)
    shares = [_windows(plan, r, w) for r in range(2) for w in range(2)]
    total = sum(r.n_frames - 1 for r in refs)
    assert sum(len(s) for s in shares) == total == len(set().union(*shares))
    assert max(len(s) for s in shares) - min(len(s) for s in shares) <= 26  # one trajectory at most
    for rank in range(2):  # each trajectory lives whole in one share: windows never cross consumers
        keys = [p.ref.key for w in range(2) for p in plan.chunks[rank][w]]
        assert len(keys) == len(set(keys))
    assert plan.steps == min(sum(len(_windows(plan, r, w)) // 8 for w in range(2)) for r in range(2))
    if shards >= 4:  # with enough shards a consumer reads only a few of them
        for r in range(2):
            for w in range(2):
                assert len({p.ref.url for p in plan.chunks[r][w]}) <= shards // 4 + 2


def test_stride_keeps_a_random_phase_per_epoch_and_shuffles_shard_order() -> None:
    refs = _refs(12, 4)
    a = plan_epoch(refs, SPEC, epoch=0, seed=0, stride=4, shuffle=True, world_size=1, workers=0, batch_size=2,
                   drop_last=True)
    b = plan_epoch(refs, SPEC, epoch=1, seed=0, stride=4, shuffle=True, world_size=1, workers=0, batch_size=2,
                   drop_last=True)
    ends_a = {p.ref.key: p.ends.tolist() for p in a.chunks[0][0]}
    ends_b = {p.ref.key: p.ends.tolist() for p in b.chunks[0][0]}
    for key, ends in ends_a.items():  # pad_start: ends start at the phase in [0, 4) and step by 4
        assert 0 <= ends[0] < 4 and all(b - a == 4 for a, b in zip(ends, ends[1:]))
    assert ends_a != ends_b
    order = lambda plan: [p.ref.url for p in plan.chunks[0][0]]  # noqa: E731
    orders = {tuple(dict.fromkeys(order(plan_epoch(refs, SPEC, epoch=e, seed=0, stride=1, shuffle=True, world_size=1,
                                                    workers=0, batch_size=2, drop_last=True)))) for e in range(6)}
    assert len(orders) > 1
    again = plan_epoch(refs, SPEC, epoch=1, seed=0, stride=4, shuffle=True, world_size=1, workers=0, batch_size=2,
                       drop_last=True)
    assert {p.ref.key: p.ends.tolist() for p in again.chunks[0][0]} == ends_b  # reproducible


def test_validation_hold_out_is_fixed_per_key_and_about_the_fraction() -> None:
    keys = [f"hotel_real_{i:06d}" for i in range(2000)]
    held = [k for k in keys if is_validation(k, 0.1)]
    assert 160 < len(held) < 240
    assert held == [k for k in keys if is_validation(k, 0.1)]
    assert set(held) <= {k for k in keys if is_validation(k, 0.2)}  # growing the fraction only adds
    half = [k for k in keys if in_fraction(k, 0.5)]
    assert 900 < len(half) < 1100 and all(in_fraction(k, 1.0) for k in keys)


def test_a_budget_is_a_fixed_nested_subset_and_fraction_halves_it() -> None:
    refs = [TrajectoryRef(f"hotel_synthetic_{i:06d}", "x.tar", 20, 64, 48, 7.0, (0, 1, 0, 1)) for i in range(1000)]
    small, large = budgeted(refs, 100), budgeted(refs, 200)
    assert len(small) == 100 and len(large) == 200 and set(small) < set(large)
    assert [r.key for r in small] == sorted(r.key for r in small)  # stored order kept
    assert budgeted(refs, None) == refs and budgeted(refs, 5000) == refs
    half = fraction_of(small, 0.5, budget=True)
    assert len(half) == 50 and set(half) < set(small)
    # Without a budget the threshold of in_fraction applies (stable when data is added).
    assert fraction_of(refs, 0.5, budget=False) == [r for r in refs if in_fraction(r.key, 0.5)]


def test_stage_budget_caps_train_and_validation(tiny_root: Path, train_cfg) -> None:
    full = stage_data("pretrain", train_cfg().stages.pretrain, train_cfg().data)
    n = len(full.everything)
    capped_cfg = train_cfg(f"stages.pretrain.max_trajectories={n - 1}")
    capped = stage_data("pretrain", capped_cfg.stages.pretrain, capped_cfg.data)
    assert len(capped.train) + len(capped.val) == n - 1 and len(capped.everything) == n


def test_half_pretrain_keeps_the_validation_set(tiny_root: Path, train_cfg) -> None:
    full = stage_data("pretrain", train_cfg().stages.pretrain, train_cfg().data)
    half_cfg = train_cfg("experiment=halfPreTrain")
    half = stage_data("pretrain", half_cfg.stages.pretrain, half_cfg.data)
    assert half.val == full.val and len(full.everything) == len(half.everything) == len(SYNTHETIC_LAYOUT[0][2])
    assert set(half.train) < set(full.train) and 0 < len(half.train) < len(full.train)
    assert not set(full.val) & set(full.train)


def test_only_the_train_split_is_ever_indexed(tiny_root: Path) -> None:
    refs, _ = scan_datasets([tiny_root / "tiny-real"], source=None, scenes=None)
    assert "tiny_real_000008" not in {r.key for r in refs}  # the test-split pedestrian
