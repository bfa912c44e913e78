"""`bench train`'s timing: sections' own times, patched methods restored, the breakdown."""

from __future__ import annotations

import time

import pytest

from binwalker.locomotion.bench import SECTIONS, SectionTimer, bench_train, timed_sections


class _Work:
    """Sleeps, recording how long each body really took (the machine may be loaded)."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = {}

    def outer(self) -> None:
        t0 = time.perf_counter()
        time.sleep(0.02)
        self.spent["outer_own"] = time.perf_counter() - t0
        self.inner()

    def inner(self) -> None:
        t0 = time.perf_counter()
        time.sleep(0.06)
        self.spent["inner"] = time.perf_counter() - t0


def test_section_timer_counts_each_call_without_its_timed_children() -> None:
    timer = SectionTimer()
    w = _Work()
    w.inner = timer.wrap("inner", w.inner)  # type: ignore[method-assign]
    w.outer = timer.wrap("outer", w.outer)  # type: ignore[method-assign]
    w.outer()
    own, inner = w.spent["outer_own"], w.spent["inner"]
    # each section holds its own body's time (and the wrapper's), the outer one without the
    # inner one's: were the child counted in it, outer would exceed own + inner
    assert inner <= timer.totals["inner"] < inner + 0.5 * own
    assert own <= timer.totals["outer"] < own + 0.5 * inner


def test_timed_sections_restore_class_and_instance_methods() -> None:
    names = {attr for targets in SECTIONS.values() for _, attr in targets}
    Obj = type("Obj", (), {**{a: (lambda self: 0) for a in names}, "step": lambda self: 1})
    env, pool, alg = Obj(), Obj(), Obj()
    own = lambda: 2  # noqa: E731  (an instance attribute, as threads_for_update sets)
    alg.update = own
    timer = SectionTimer()
    with timed_sections(timer, {"env": env, "pool": pool, "alg": alg}):
        assert env.step() == 1 and alg.update() == 2
        assert "step" in vars(env)
    assert "step" not in vars(env) and alg.update is own
    assert set(timer.totals) == {"env_other", "ppo_update"}


def test_bench_train_breakdown_adds_up_to_the_iteration() -> None:
    out = bench_train(num_envs=8, iterations=1, update_threads=1)
    parts = out["breakdown_s"]
    assert set(parts) == {*SECTIONS, "other"}
    assert all(v >= 0 for k, v in parts.items() if k != "other")
    assert parts["physics"] > 0 and parts["ppo_update"] > 0 and parts["policy_inference"] > 0
    assert sum(parts.values()) == pytest.approx(out["iteration_s"], abs=1e-3)
    assert out["ratio"] == pytest.approx(out["env_steps_per_s"] / out["raw_env_steps_per_s"], 0.01)
