"""The run loop keeps its set-up's objects out of the garbage collector's scans."""

from __future__ import annotations

import gc

import pytest

from wmm_qp.paths import TASKS_DIR
from wmm_qp.runtime import run_task
from wmm_qp.task import load_task


def test_the_heap_is_frozen_during_the_ticks_and_released_after_the_run(robot):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.05)
    frozen_during: list[int] = []

    def hook(i, log) -> None:
        frozen_during.append(gc.get_freeze_count())

    before = gc.get_freeze_count()
    run_task(task, robot=robot, tick_hooks=(hook,))
    assert len(frozen_during) == task.n_ticks
    assert min(frozen_during) > 10_000  # the models, kernels and bindings of the set-up
    assert gc.get_freeze_count() == before == 0


def test_the_heap_is_released_when_a_tick_raises(robot):
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=0.05)

    def hook(i, log) -> None:
        raise RuntimeError("a hook that fails")

    with pytest.raises(RuntimeError, match="a hook that fails"):
        run_task(task, robot=robot, tick_hooks=(hook,))
    assert gc.get_freeze_count() == 0
