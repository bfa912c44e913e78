"""The arm as the mission drives it: a primitive motion or a grasp session at a time.

Each tick the arm yields `goal` (arm joint targets [rad], base height offset [m] and pitch
[rad] for the leg controller) and `gripper` (gripper joint target [rad]). Motions come from the
manipulation layer (`Manipulator`); the mission never fakes one it cannot produce: a primitive
or a session step that fails sets `motion_error` with the reason.
"""

from __future__ import annotations

import numpy as np

from binwalker.mission.interfaces import (
    GRASP_PHASES,
    ArmGoal,
    ArmMotion,
    GraspSession,
    Manipulator,
    Proprio,
)
from binwalker.mission.tracks import Track
from binwalker.robot import constants as C


class Arm:
    """The current arm motion (`motion`, started at `motion_t0` [s]) or grasp `session`.

    `manipulation_reason`: why there is no manipulation layer (when `manipulator` is None); a
    grasp session asked for then fails its IK with that reason (`grasp_failed("ik")`)."""

    def __init__(self, manipulator: Manipulator | None, manipulation_reason: str) -> None:
        self.manipulator = manipulator
        self.manipulation_reason = manipulation_reason
        self.goal = ArmGoal(C.ARM_REST_Q.copy())  # last commanded arm goal
        self.gripper = C.GRIPPER_Q_CLOSED
        self.motion: ArmMotion | None = None
        self.motion_t0 = 0.0
        self.motion_error: str | None = None
        self.session: GraspSession | None = None
        self.session_failure = ""  # failure of a session for a target without manipulation

    # --- starting ----------------------------------------------------------------------------
    def start_primitive(self, name: str, gripper: float, t: float) -> None:
        """Start primitive `name` at time `t` [s] from the current goal; one the manipulation
        layer cannot produce sets `motion_error` with its reason."""
        assert self.manipulator is not None
        try:
            motion = self.manipulator.primitive(name, self.goal, gripper)
        except (RuntimeError, ValueError) as exc:
            self.motion_error = f"{name}: {exc}"
            return
        self.motion, self.motion_t0 = motion, t

    def start_grasp(self, target: Track | None, pr: Proprio) -> None:
        """A grasp session for `target` (world-frame estimate, its attempt `plan`), planned
        (IK) right away."""
        self.session, self.session_failure = None, ""
        if self.manipulator is None:
            self.session_failure = self.manipulation_reason
            return
        assert target is not None
        self.session = self.manipulator.start_grasp(
            target.kind,
            target.p_world.copy(),
            None if target.axis_world is None else target.axis_world.copy(),
            attempt=target.plan,
        )
        self._step_session(pr, 0.0)

    def rest(self, t: float) -> None:
        """The arm to its rest pose, the gripper as it is (nothing without a manipulator)."""
        if self.manipulator is not None:
            self.start_primitive("rest-pose", self.gripper, t)

    def rest_after_loading(self, t: float) -> None:
        """The arm to its rest pose after a grasp, unless the session already takes it there
        (after loading the item)."""
        if self.session_phase == "rest-pose":
            return
        self.end_session()
        self.start_primitive("rest-pose", self.gripper, t)

    def end_session(self) -> None:
        self.session = None

    def stop_motion(self) -> None:
        self.motion = None

    # --- each tick -----------------------------------------------------------------------------
    def update(self, pr: Proprio, dt: float, phase: str) -> None:
        """Advance by `dt` [s] in mission phase `phase` (a state's value): the session steps in
        its own grasp phases (IK is planned once, on entry) while no primitive runs; a running
        primitive sets the goal."""
        session = self.session
        if (
            session is not None
            and self.motion is None
            and phase in GRASP_PHASES
            and phase != "ik"
            and session.phase not in ("failed", "done")
        ):
            self._step_session(pr, dt)
        if self.motion is not None:
            q, g, h, p = self.motion.sample(min(pr.t - self.motion_t0, self.motion.duration))
            self.goal, self.gripper = ArmGoal(np.asarray(q, float), float(h), float(p)), float(g)

    def _step_session(self, pr: Proprio, dt: float) -> None:
        assert self.session is not None
        try:
            goal = self.session.update(dt, pr)
        except (RuntimeError, ValueError) as exc:
            self.motion_error = f"grasp {self.session.phase}: {exc}"
            return
        self.goal, self.gripper = goal, float(self.session.gripper)

    # --- queries -------------------------------------------------------------------------------
    def motion_done(self, t: float) -> bool:
        """The running primitive has played to its end by time `t` [s]."""
        return self.motion is not None and t - self.motion_t0 >= self.motion.duration

    @property
    def holding(self) -> bool:
        """A grasp session is under way and has not failed."""
        return self.session is not None and self.session.phase != "failed"

    @property
    def session_phase(self) -> str | None:
        return None if self.session is None else self.session.phase

    def phase_past(self, phase: str) -> bool:
        """The grasp session has moved beyond grasp phase `phase`."""
        if self.session is None or self.session.phase == "failed":
            return False
        return GRASP_PHASES.index(self.session.phase) > GRASP_PHASES.index(phase)

    def grasp_failed(self, kind: str) -> bool:
        """The session failed with `failure_kind` `kind` ("ik", "missed", "dropped"); without a
        manipulation layer, the IK of the session asked for fails."""
        if self.session is None:
            return kind == "ik" and bool(self.session_failure)
        return self.session.phase == "failed" and self.session.failure_kind == kind

    def phase_finished(self, phase: str) -> bool:
        """The session finished grasp phase `phase` (or failed in it: the failure guards then
        pick the way out); never for IK, whose outcome has guards of its own."""
        if self.session is None or phase not in GRASP_PHASES or phase == "ik":
            return False
        return self.phase_past(phase) or self.session.phase == "failed"

    @property
    def lost_at(self) -> np.ndarray | None:
        """Where the session's gripper was when it lost the item (world (3,) [m]), or None."""
        return None if self.session is None else getattr(self.session, "lost_at", None)

    @property
    def failure(self) -> str:
        """Why the grasp session failed (or could not start)."""
        return self.session.failure if self.session is not None else self.session_failure
