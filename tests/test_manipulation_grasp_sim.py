"""One physical grasp: the standing robot picks a 0.5 L bottle off the ground and loads it."""

from __future__ import annotations

from binwalker.manipulation.evaluation import run_grasp_trial


def test_standing_robot_grasps_a_bottle_and_loads_it_into_the_cabinet() -> None:
    trial = run_grasp_trial("bottle_500ml", 0.55, 0.0, 0.3)
    assert trial.success, trial.failure
    assert 3.0 < trial.cycle_time < 15.0
    assert trial.ik_ms and max(trial.ik_ms) < 200.0


def test_item_out_of_reach_fails_with_the_ik_reason() -> None:
    trial = run_grasp_trial("bottle_500ml", 1.2, 0.0, 0.0, max_time=2.0)
    assert not trial.success
    assert "unreachable" in trial.failure and "out_of_reach" in trial.failure
