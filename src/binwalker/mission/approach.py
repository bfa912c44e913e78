"""Walking up to the target until it lies in the grasp workspace: the approach pose on the map,
then the final straight servo on fresh detections where that stretch is clear.

World frame: x, y [m], yaw [rad]; the servo works on the target's base-frame position.
"""

from __future__ import annotations

import math

import numpy as np

from binwalker.mission.behaviours import approach_pose, room_beyond, servo_to_item
from binwalker.mission.config import ApproachConfig, GraspConfig
from binwalker.mission.interfaces import Proprio
from binwalker.mission.navigation import Navigator
from binwalker.mission.planning import (
    TURN_DRIFT,
    OccupancyGrid,
    Twist,
    VelocityLimits,
    line_free,
    wrap,
)
from binwalker.mission.targets import Targets
from binwalker.world.scene import Pose2D

Pose3 = tuple[float, float, float]  # x, y [m], yaw [rad]
# a retry's base pose: the servo stops within PLAN_SERVO_STOP [m] of the planned stand-off,
# and the grasp starts with the item within PLAN_STANDOFF_TOL of it and the heading within
# PLAN_HEADING_TOL [rad] of the planned side's (approach poses come in 22.5 deg steps)
PLAN_SERVO_STOP = 0.03
PLAN_STANDOFF_TOL = 0.04
PLAN_HEADING_TOL = math.radians(25.0)


class Approach:
    """The approach to `Targets.target` at stand-off `standoff` [m] (the item that far ahead
    of the base centre), walked by the `Navigator`.

    Far from the item the robot walks the grid to the approach pose (`goal`). Within the
    stand-off + 0.45 m it servos straight at the item, but only where that straight walk
    keeps clear of the map (`servo_free`); refused once for this target, it walks the grid
    to the approach pose and servos only from there.
    """

    def __init__(
        self,
        targets: Targets,
        navigator: Navigator,
        grasp: GraspConfig,
        cfg: ApproachConfig,
        velocity: VelocityLimits,
    ) -> None:
        self._targets, self._nav = targets, navigator
        self._grasp, self._cfg, self._velocity = grasp, cfg, velocity
        self.standoff = grasp.grasp_x
        # a retry's plan (`use_plan`): the side to approach from (None: from where the robot
        # is) and whether the grasp waits for the base to stand at the planned stand-off
        self.heading: float | None = None
        self.strict = False
        self._servo_refused = False  # the final servo was refused for this target (obstacle)
        self._servo_final = False  # servoing from the approach pose reached after a refusal
        # the approach pose itself, where the walk goes to a point `lookback_m` before it
        self.end: Pose3 | None = None

    def restart(self) -> None:
        """A fresh approach to the target: nominal stand-off, the servo allowed again."""
        self._servo_refused = self._servo_final = False
        self.standoff = self._grasp.grasp_x
        self.heading, self.strict = None, False

    def use_plan(self, standoff: float, heading: float | None) -> None:
        """A retry's approach: stand-off `standoff` [m] (inside the workspace), from the side
        whose base heading is `heading` [rad] (None: from where the robot stands). With a
        heading the walk goes to that side's approach pose before any servo; the grasp waits
        until the base stands there (`at_plan`)."""
        lo, hi = self._grasp.workspace_x
        self.standoff = float(np.clip(standoff, lo + 0.01, hi - 0.01))
        self.heading, self.strict = heading, True
        self.end = None  # the side's approach pose is found again (`goal`)
        self._servo_final = False
        self._servo_refused = heading is not None

    def at_plan(self, pr: Proprio) -> bool:
        """The base stands as the retry planned: the item within `PLAN_STANDOFF_TOL` of the
        stand-off, the base within `PLAN_HEADING_TOL` of the heading (always, without a plan)."""
        if not self.strict:
            return True
        p = self._targets.in_base(pr)
        if abs(float(p[0]) - self.standoff) > PLAN_STANDOFF_TOL:
            return False
        if self.heading is None:
            return True
        # the side's approach pose, as found on the map (the planned heading where free)
        heading = self.end[2] if self.end is not None else self.heading
        return abs(wrap(pr.yaw - heading)) <= PLAN_HEADING_TOL

    def plan(self, pr: Proprio, why_not: str) -> None:
        """Walk to the approach pose (`goal`); none free: the walk is blocked with `why_not`."""
        goal = self.goal(pr)
        if goal is None:
            self._nav.block(why_not)
            return
        self._nav.set_goal(goal)

    def goal(self, pr: Proprio) -> Pose3 | None:
        """The approach pose (`approach_pose`), moved back along its heading by `lookback_m`
        where that point and the stretch to the pose are free: from there the item is well
        inside the image, and the servo walks the rest on fresh detections. Sets `end`."""
        target = self._targets.target
        assert target is not None
        item = (float(target.p_world[0]), float(target.p_world[1]))
        here = (float(pr.p_world[0]), float(pr.p_world[1]))
        if self.heading is not None:  # the side chosen: directions nearest it first
            here = (item[0] - math.cos(self.heading), item[1] - math.sin(self.heading))
        grid = self._nav.grids.walk

        def pose_on(g: OccupancyGrid) -> Pose3 | None:
            return approach_pose(
                item,
                here,
                self.standoff,
                g,
                sweep=self._cfg.sweep_m,
                sweep_clearance=self._cfg.sweep_clearance,
            )

        goal = pose_on(grid)
        if goal is None and grid.soft is not None:
            # an item near a step edge (on a raised patch, close to its edge): from a pose
            # beside the edge after all; the relaxed copy is built only here
            goal = pose_on(grid.relaxed())
        self.end = goal
        back = self._cfg.lookback_m
        if goal is None or back <= 0.0:
            return goal
        x, y, yaw = goal
        bx, by = x - back * math.cos(yaw), y - back * math.sin(yaw)
        if grid.is_free(bx, by) and line_free(grid, (bx, by), (x, y)):
            return bx, by, yaw
        return goal

    def servo_free(self, pose: Pose2D, sweep: bool) -> bool:
        """Whether the straight walk to the point `standoff` short of the target keeps clear
        of the map (`servo_clearance`), with the nose (0.4 m ahead there) off the footprints
        and, with `sweep`, the ground `sweep_m` beyond the item clear (see `approach_pose`)."""
        target = self._targets.target
        assert target is not None
        tx, ty = float(target.p_world[0]), float(target.p_world[1])
        d = math.hypot(tx - pose.x, ty - pose.y)
        if d < 1e-6:
            return False
        ux, uy = (tx - pose.x) / d, (ty - pose.y) / d
        end = (tx - self.standoff * ux, ty - self.standoff * uy)
        nose = (end[0] + 0.4 * ux, end[1] + 0.4 * uy)
        grid = self._nav.grids.servo
        if not (line_free(grid, (pose.x, pose.y), end) and grid.clearance_at(*nose) > 0.05):
            return False
        if not sweep:
            return True
        cfg = self._cfg  # and the ground beyond the item, where loading swings the gripper
        room = room_beyond(grid, (tx, ty), math.atan2(uy, ux), cfg.sweep_m)
        return room >= cfg.sweep_clearance

    def walk(self, pr: Proprio, pose: Pose2D) -> Twist:
        """This tick's twist toward the target (base at `pr`, planar `pose`)."""
        nav = self._nav
        p = self._targets.in_base(pr)
        dist = math.hypot(p[0], p[1])
        if dist < self.standoff + 0.45:
            # Refused once for this target, the servo waits until the walk round the obstacle
            # has arrived at its approach pose (else it would flap between servo and path each
            # tick) and then only fine-tunes from there, the pose having been chosen for the
            # loading sweep (`approach_pose`).
            arrived = self._servo_refused and nav.arrived and nav.goal is not None
            if self._servo_final or arrived:
                ok = self._servo_final = self.servo_free(pose, sweep=False)
            else:
                ok = not self._servo_refused and self.servo_free(pose, sweep=True)
            if ok:
                stop_x = PLAN_SERVO_STOP if self.strict else 0.05
                return servo_to_item(
                    p, self.standoff, self._velocity, 0.6 * self._grasp.workspace_y, stop_x
                )
            self._servo_refused = True
            end = self.end
            if arrived and end is not None and nav.goal != end:
                nav.set_goal(end)  # no servo from the look-back pose: walk on to the pose
        if nav.goal is None:
            goal = self.goal(pr)
            if goal is None:
                nav.block("no free pose to grasp the item from (map)")
                return Twist()
            nav.set_goal(goal)
        # the approach's tight final turn drifts in and out of its tolerance: allow for it
        return nav.follow(pose, nav.grids.walk, turn_drift=TURN_DRIFT)
