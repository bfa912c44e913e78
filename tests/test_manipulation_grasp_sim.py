"""One physical grasp: the standing robot picks a 0.5 L bottle off the ground and loads it."""

from __future__ import annotations

from binwalker.manipulation.evaluation import run_grasp_trial


def test_standing_robot_grasps_a_bottle_and_loads_it_into_the_cabinet() -> None:
    trial = run_grasp_trial("bottle_500ml", 0.55, 0.0, 0.3)
    assert trial.success, trial.failure
    assert 3.0 < trial.cycle_time < 15.0
    assert trial.ik_ms and max(trial.ik_ms) < 200.0


def test_a_cup_and_a_crushed_bottle_are_held_to_the_cabinet() -> None:
    """A cup's taper lets the jaws close on by 0.15-0.3 rad while it is held, and a crushed
    bottle swept 20 mm across the ground onto the fixed jaw ends up held off centre: with the
    earlier slip threshold (0.15 rad for every item) and thin-item margin (20 mm) both
    failed."""
    for kind, x, y, yaw in (("cup", 0.55, 0.05, 0.3), ("bottle_500ml_crushed", 0.7, 0.1, -0.5)):
        trial = run_grasp_trial(kind, x, y, yaw)
        assert trial.success, (kind, trial.failure)


def test_item_out_of_reach_fails_with_the_ik_reason() -> None:
    trial = run_grasp_trial("bottle_500ml", 1.2, 0.0, 0.0, max_time=2.0)
    assert not trial.success
    assert "unreachable" in trial.failure and "out_of_reach" in trial.failure


def _executor_on_ideal_robot(stop_q, steps: int = 1200):
    """Run a GraspExecutor on a robot that tracks every command exactly; the gripper closes
    until `stop_q(executor)` [rad] (where the item stops the jaw). Returns the executor."""
    import numpy as np

    from binwalker.manipulation.executor import GraspExecutor
    from binwalker.manipulation.sim import RobotObs
    from binwalker.robot import constants as C

    ex = GraspExecutor("bottle_500ml", np.array([0.62, 0.0, 0.0325]), np.array([0.0, 1.0, 0.0]))
    q, grip, h, pitch = C.ARM_REST_Q.copy(), C.GRIPPER_Q_CLOSED, C.NOMINAL_BASE_HEIGHT, 0.0
    for _ in range(steps):
        c, s = np.cos(pitch), np.sin(pitch)
        rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # + pitch: nose down
        cmd = ex.update(0.01, RobotObs(q, grip, np.array([0.0, 0.0, h]), rot))
        if ex.done:
            break
        q, grip = cmd.q[:6].copy(), min(float(cmd.q[6]), stop_q(ex))
        h = C.NOMINAL_BASE_HEIGHT + cmd.base_height_offset + ex.base_offset_bias
        pitch = cmd.base_pitch
    return ex


def test_a_jaw_held_open_on_top_of_the_item_is_a_missed_grasp() -> None:
    ex = _executor_on_ideal_robot(lambda ex: -1.25)  # the jaw never closes from its opening
    assert ex.state == "failed" and "jaw held open" in (ex.failure or ""), ex.log


def test_an_item_slipping_out_while_lifting_fails_the_lift() -> None:
    # Held at -0.76 rad (a 65 mm bottle); during the lift the jaw closes 0.3 rad further.
    ex = _executor_on_ideal_robot(lambda ex: -0.46 if ex.state == "lift" else -0.76)
    assert ex.state == "failed" and "slipping" in (ex.failure or ""), ex.log
    assert [s for _, s in ex.log][-2] == "lift"
    held = _executor_on_ideal_robot(lambda ex: -0.76)
    assert "lift" in [s for _, s in held.log] and "slipping" not in (held.failure or "")


def test_the_loaded_item_rises_clear_before_the_arm_swings_out() -> None:
    """Until the tool is above a bench seat (0.47 m; 0.55 m with the item hanging below it),
    it stays behind the item's ground position: the loading motion from the lift pose swung
    it 0.2-0.3 m beyond, caught a crushed bottle under a bench seat and flung it (hard_02)."""
    import numpy as np

    from binwalker.manipulation.executor import GraspExecutor
    from binwalker.manipulation.sim import RobotObs
    from binwalker.robot import constants as C

    for x_item, y_item in ((0.62, 0.0), (0.72, -0.06)):
        item = np.array([x_item, y_item, 0.0325])
        ex = GraspExecutor("bottle_500ml", item, np.array([0.0, 1.0, 0.0]))
        q, grip, h, pitch = C.ARM_REST_Q.copy(), C.GRIPPER_Q_CLOSED, C.NOMINAL_BASE_HEIGHT, 0.0
        beyond, states = [], set()
        for _ in range(2000):
            c, s = np.cos(pitch), np.sin(pitch)
            rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
            cmd = ex.update(0.01, RobotObs(q, grip, np.array([0.0, 0.0, h]), rot))
            if ex.done or ex.state == "release":
                break
            q, grip = cmd.q[:6].copy(), min(float(cmd.q[6]), -0.76)  # held: a 65 mm bottle
            h = C.NOMINAL_BASE_HEIGHT + cmd.base_height_offset + ex.base_offset_bias
            pitch = cmd.base_pitch
            if ex.state in ("lift", "load"):
                states.add(ex.state)
                p, _ = ex.ik.tool_pose(np.concatenate([[h, pitch], q]))
                if p[2] < 0.55:
                    beyond.append(p[0] - x_item)
        assert states == {"lift", "load"} and ex.state == "release", (ex.state, ex.failure)
        assert max(beyond) < 0.02, f"tool {max(beyond):.2f} m beyond the item below 0.55 m"
