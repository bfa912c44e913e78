"""The locomotion evaluation protocol, as `binwalker eval locomotion` runs it.

`EvalProtocol()` is the standard protocol (flat ground, 50 episodes of 20 s, the shipped policy
behind its pose envelope); its fields are the command's flags. `run_protocol(p)` checks it,
turns it into an `evaluate.EvalConfig` (terrain defaults included) and runs it on one seed or
pooled over several."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from binwalker.errors import UserError
from binwalker.estimation.onboard import STATE_SOURCES

if TYPE_CHECKING:
    from binwalker.locomotion.evaluate import EvalConfig

# rough-ground and steps protocols: walk at this speed with a random heading (`fixed_vx`)
FIXED_VX_BY_TERRAIN = {"rough": 0.4, "steps": 0.35}
MAX_STEP_HEIGHT_M = 0.2


class ProtocolError(UserError):
    """A request the protocol cannot run; the message names the flag at fault."""


@dataclass
class EvalProtocol:
    """One evaluation request; None fields take the protocol's defaults."""

    terrain: str = "flat"  # flat | rough | steps (concentric rings of steps round the start)
    episodes: int = 50
    episode_s: float = 20.0
    push: float = 0.0  # push magnitude [m/s]
    push_jitter: float = 2.0  # [s] each push lands up to this much later
    fixed_vx: float | None = None  # None: 0.4 m/s on rough, 0.35 on steps, random on flat
    fixed_wz: float = 0.0  # with a fixed speed: turn rate [rad/s], random sign
    step_height: float = 0.05  # steps terrain [m]
    spawn_spread: float = 0.0  # [m] start anywhere within this distance of the origin
    policy: str | None = None  # policy folder (None: the shipped one)
    pyramidal: bool = False  # diagnostic: the training contact model
    contact_timeconst: float | None = None  # diagnostic: every geom's contact time constant [s]
    leg_contact_timeconst: float | None = None  # the robot's legs [s] (None: as deployed)
    symmetrize: bool = False  # act with the policy's left-right symmetric part
    pose_edge: bool = False  # stress test: raised, strongly pitched poses
    walking_hip_rise: float | None = None  # pose envelope [m] (None: the policy folder's)
    no_pose_envelope: bool = False  # every command reaches the network as drawn
    state: str = "truth"  # what the policy observes: "estimator" or "truth"
    seed: int = 0
    seeds: list[int] | None = None  # run these seeds instead of `seed`, pooled
    jobs: int = 1  # with `seeds`: processes at a time


def eval_config(p: EvalProtocol) -> EvalConfig:
    """The `evaluate.EvalConfig` of `p`, checked (before any worker starts): ProtocolError."""
    from binwalker.locomotion.evaluate import EvalConfig
    from binwalker.locomotion.policy import (
        DEFAULT_POLICY_DIR,
        check_walking_hip_rise,
        policy_deployment,
    )

    hip_rise = p.walking_hip_rise
    if hip_rise is None:  # the policy folder's deployment setting
        hip_rise = policy_deployment(Path(p.policy or DEFAULT_POLICY_DIR)).walking_hip_rise
    if p.no_pose_envelope and p.walking_hip_rise is not None:
        raise ProtocolError("--walking-hip-rise and --no-pose-envelope exclude each other")
    try:  # one bound, the policy's own
        check_walking_hip_rise(hip_rise)
    except ValueError as e:
        raise ProtocolError(f"--walking-hip-rise: {e}") from None
    cfg = EvalConfig(
        terrain=p.terrain,
        episodes=p.episodes,
        episode_s=p.episode_s,
        push=p.push,
        push_jitter_s=p.push_jitter,
        pyramidal=p.pyramidal,
        contact_timeconst=p.contact_timeconst,
        leg_contact_timeconst=p.leg_contact_timeconst,
        symmetrize=p.symmetrize,
        pose_edge=p.pose_edge,
        walking_hip_rise=None if p.no_pose_envelope else hip_rise,
        fixed_vx=p.fixed_vx,
        fixed_wz=p.fixed_wz,
        step_height=p.step_height,
        spawn_spread=p.spawn_spread,
        state=p.state,
        seed=p.seed,
    )
    if cfg.fixed_vx is None:
        cfg.fixed_vx = FIXED_VX_BY_TERRAIN.get(cfg.terrain)
    if p.state not in STATE_SOURCES:
        raise ProtocolError(f"--state {p.state!r}: expected {' or '.join(STATE_SOURCES)}")
    if not 0.0 <= cfg.step_height <= MAX_STEP_HEIGHT_M:
        raise ProtocolError(f"--step-height {cfg.step_height} m: expected 0 to 0.2 m")
    return cfg


def run_protocol(p: EvalProtocol, monitor: Any = None, on_seed: Any = None) -> dict[str, Any]:
    """Evaluate the policy of `p`: the metrics of `evaluate.evaluate` (one seed) or
    `evaluate.evaluate_seeds` (pooled). ProtocolError before anything runs on a bad request.
    monitor / on_seed: observers of the episodes (one seed) / of each seed's report."""
    from binwalker.locomotion.evaluate import evaluate, evaluate_seeds
    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR

    cfg = eval_config(p)
    policy_dir = Path(p.policy) if p.policy else DEFAULT_POLICY_DIR
    if p.seeds:
        return evaluate_seeds(cfg, p.seeds, policy_dir, jobs=p.jobs, on_seed=on_seed)
    return evaluate(cfg, policy_dir, monitor=monitor)
