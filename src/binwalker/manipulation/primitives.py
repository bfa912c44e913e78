"""The six joint-space primitives (paper Sec. III-B) and a runner stepped in simulated time.

`litter-loading`, `box-reaching`, `box-opening`, `rest-pose`, `open-gripper`, `close-gripper`.
Each is a `JointTrajectory` through keyframes fitted to our cabinet model (designed with the
reduced model's IK and collision checks, see `tests/test_manipulation_primitives.py`, which
re-checks the geometry and runs them in the full simulation):

- Loading: the arm folds up with the wrist pointing back over the cabinet; the held item's
  centre ends about 0.33 m above the cabinet's open top, over its centre; joint6 turns a
  quarter turn so the jaws are side by side and the item's axis near vertical: opening the
  gripper lets it fall in along its axis. (With the fixed jaw on top instead, the item stays
  on the opened moving jaw, whose bent pad holds it like a tray.) The upper arm must stay at
  or beyond the vertical (joint2 >= ~1.57): leaning back it would hit the cabinet's front wall.
- Box reaching: joint1 turns the arm about 125 deg to the left while the arm is folded up,
  then the wrist comes down behind the handle bar with the jaws pointing back-left, the fixed
  jaw horizontal just under the bar, and slides 8 cm along the jaws to take the bar between
  them (a hook: lifting pushes the bar with the fixed jaw).
- Box opening: the tool rises 0.12 m straight up (handle lift 0.114 m and a margin), holds
  while the litter slides out of the open door, then goes back down so the mechanism closes.
- Rest pose: `C.ARM_REST_Q`; from the handle it retreats along the jaws first, then turns back
  with the arm folded up.

Use::

    runner = PrimitiveRunner(make_primitive("box-reaching", q_now))   # q_now: (7,) arm+gripper
    while not runner.done:
        q_des = runner.step(dt)        # (7,) [rad]: arm PD targets and gripper target
"""

from __future__ import annotations

import numpy as np

from binwalker.manipulation.grasp import JAW_OPEN_NARROW, SQUEEZE_TARGET
from binwalker.manipulation.keyframes import CabinetKeyframes, design_keyframes
from binwalker.manipulation.trajectory import JointTrajectory, Keyframe
from binwalker.robot import cabinet as cabinet_model
from binwalker.robot import constants as C

PRIMITIVES: tuple[str, ...] = (
    "litter-loading",
    "box-reaching",
    "box-opening",
    "rest-pose",
    "open-gripper",
    "close-gripper",
)

LOAD_WRIST_TURN = np.pi / 2  # [rad] joint6 at the loading pose
LOAD_SPEED = 0.35  # fraction of the joint speed limits while carrying an item (it slips faster)
BOX_OPEN_HOLD = 2.0
# With the door open the basket is rocked between the top two lift keyframes: items lying
# across the slope (axis along y) do not slide at 26 deg with friction 0.7 unless shaken.
SHAKE_CYCLES = 8
SHAKE_SPEED = 1.0  # [s] with the door open, for the litter to slide out
GRIPPER_TIME = 0.6  # [s] for a full open / close


class PrimitiveUnavailableError(RuntimeError):
    """The primitive cannot run on this robot geometry (the message says why)."""


def cabinet_keyframes() -> CabinetKeyframes:
    """Keyframes for the current cabinet geometry (designed once per cabinet position)."""
    return design_keyframes(tuple(float(v) for v in cabinet_model.CABINET_POS_BASE))


def _near(q: np.ndarray, ref: np.ndarray, tol: float) -> bool:
    return bool(np.max(np.abs(np.asarray(q)[:6] - ref)) < tol)


def primitive_keyframes(
    name: str, q_now: np.ndarray, gripper_open: float = JAW_OPEN_NARROW
) -> tuple[Keyframe, ...]:
    """Keyframes of primitive `name` starting from the configuration `q_now` (7,)."""
    q_now = np.asarray(q_now, float)
    kf = cabinet_keyframes()
    if name in ("box-reaching", "box-opening") and not kf.box_reachable:
        raise PrimitiveUnavailableError(f"{name}: {kf.box_problem}")
    if name == "open-gripper":
        return (Keyframe(gripper=gripper_open, min_time=GRIPPER_TIME, hold=0.1),)
    if name == "close-gripper":
        return (Keyframe(gripper=SQUEEZE_TARGET, min_time=GRIPPER_TIME, hold=0.3),)
    if name == "litter-loading":
        # Wrist turned a quarter turn (towards the side it is already turned to): the jaws side
        # by side, the held item's axis near vertical; opening lets it fall out along its axis.
        turn = LOAD_WRIST_TURN if q_now[5] >= 0.0 else -LOAD_WRIST_TURN
        carry, load = kf.carry.copy(), kf.load.copy()
        carry[5] = load[5] = turn
        return (
            Keyframe(carry, speed_scale=LOAD_SPEED),
            Keyframe(load, speed_scale=LOAD_SPEED, hold=0.3),
        )
    if name == "box-reaching":
        return (
            Keyframe(kf.box_up, speed_scale=0.6),
            Keyframe(kf.pre_hook, speed_scale=0.5),
            Keyframe(kf.hook, speed_scale=0.2, min_time=0.8, hold=0.2),
        )
    if name == "box-opening":
        lifts = tuple(Keyframe(q, speed_scale=0.2) for q in kf.lifts)
        top, below = kf.lifts[-1], kf.lifts[-2]
        shake = tuple(
            Keyframe(q, speed_scale=SHAKE_SPEED, min_time=0.12)
            for _ in range(SHAKE_CYCLES)
            for q in (below, top)
        )
        return (
            *lifts[:-1],
            Keyframe(top, speed_scale=0.2, hold=0.5),
            *shake,
            Keyframe(top, speed_scale=0.2, hold=BOX_OPEN_HOLD),
            *(Keyframe(q, speed_scale=0.2) for q in reversed(kf.lifts[:-1])),
            Keyframe(kf.hook, speed_scale=0.2, hold=0.3),
        )
    if name == "rest-pose":
        frames: list[Keyframe] = []
        if abs(q_now[0]) > 1.2:  # at the handle: retreat along the jaws, turn back folded up
            if _near(q_now, kf.hook, 0.4):
                frames.append(Keyframe(kf.pre_hook, speed_scale=0.3))
            frames.append(Keyframe(kf.box_up, speed_scale=0.6))
        frames.append(Keyframe(C.ARM_REST_Q, speed_scale=0.6))
        return tuple(frames)
    raise ValueError(f"unknown primitive {name!r}; expected one of {PRIMITIVES}")


def make_primitive(
    name: str, q_now: np.ndarray, gripper_open: float = JAW_OPEN_NARROW
) -> JointTrajectory:
    """The trajectory of primitive `name` from `q_now` (7,) = arm (6) + gripper [rad]."""
    return JointTrajectory(q_now, primitive_keyframes(name, q_now, gripper_open))


class PrimitiveRunner:
    """Steps one trajectory in simulated time; `step(dt)` returns the (7,) joint targets."""

    def __init__(self, trajectory: JointTrajectory, name: str = "") -> None:
        self.trajectory = trajectory
        self.name = name
        self.t = 0.0

    @property
    def done(self) -> bool:
        return self.t >= self.trajectory.duration

    def step(self, dt: float) -> np.ndarray:
        """Advance by dt [s] of simulated time; targets (arm 6 + gripper) [rad]."""
        if dt < 0:
            raise ValueError(f"dt must be >= 0 s, got {dt}")
        self.t += dt
        return self.trajectory.sample(self.t)[0]


class PrimitiveSequence:
    """Runs primitives one after another (e.g. the unloading chain), each from where the
    previous one ended. `step(dt)` -> (7,) targets; `current` names the running primitive."""

    def __init__(
        self, names: tuple[str, ...], q_now: np.ndarray, gripper_open: float = JAW_OPEN_NARROW
    ) -> None:
        for n in names:
            if n not in PRIMITIVES:
                raise ValueError(f"unknown primitive {n!r}; expected one of {PRIMITIVES}")
        kf = cabinet_keyframes()
        blocked = [n for n in names if n in ("box-reaching", "box-opening")]
        if blocked and not kf.box_reachable:  # refuse the whole chain up front
            raise PrimitiveUnavailableError(f"{blocked[0]}: {kf.box_problem}")
        self.names = names
        self.gripper_open = gripper_open
        self.index = 0
        self.q_cmd = np.asarray(q_now, float).copy()
        self._runner = self._start(0)
        self.t = 0.0

    def _start(self, k: int) -> PrimitiveRunner:
        traj = make_primitive(self.names[k], self.q_cmd, self.gripper_open)
        return PrimitiveRunner(traj, self.names[k])

    @property
    def current(self) -> str:
        return self.names[self.index] if self.index < len(self.names) else ""

    @property
    def done(self) -> bool:
        return self.index >= len(self.names)

    def step(self, dt: float) -> np.ndarray:
        self.t += dt
        if self.done:
            return self.q_cmd.copy()
        self.q_cmd = self._runner.step(dt)
        if self._runner.done:
            self.index += 1
            if not self.done:
                self._runner = self._start(self.index)
        return self.q_cmd.copy()
