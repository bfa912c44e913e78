"""The mirror maps of `locomotion.symmetry` agree with the physics of the robot."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from tensordict import TensorDict

from binwalker.locomotion import symmetry as S
from binwalker.locomotion.interface import BaseCommand
from binwalker.locomotion.observation import ARM_DIM, FRAME_DIM, quat_to_mat
from binwalker.locomotion.policy import LocomotionPolicy
from binwalker.robot import constants as C
from binwalker.robot.index import RobotIndex

CRITIC_DIM = FRAME_DIM + ARM_DIM + 13


def _mirror_state(model: mujoco.MjModel, d: mujoco.MjData, idx: RobotIndex) -> mujoco.MjData:
    """The robot's state reflected in the world x-z plane (written independently of the maps
    under test: swapped legs by name, every hinge signed by its axis)."""
    m = mujoco.MjData(model)
    bq, bv = idx.base_qpos, idx.base_qvel
    m.qpos[bq[:3]] = d.qpos[bq[:3]] * [1, -1, 1]
    w, x, y, z = d.qpos[bq[3:]]
    m.qpos[bq[3:]] = (w, -x, y, -z)
    m.qvel[bv[:3]] = d.qvel[bv[:3]] * [1, -1, 1]  # world linear velocity: a vector
    m.qvel[bv[3:]] = d.qvel[bv[3:]] * [-1, 1, -1]  # body angular velocity: an axial vector
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        partner = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}.get(name[:2], name[:2])
        src = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, partner + name[2:])
        sign = -1.0 if abs(model.jnt_axis[j][1]) < 0.5 else 1.0  # about x or z: flips
        m.qpos[model.jnt_qposadr[j]] = sign * d.qpos[model.jnt_qposadr[src]]
        m.qvel[model.jnt_dofadr[j]] = sign * d.qvel[model.jnt_dofadr[src]]
    mujoco.mj_forward(model, m)
    return m


def _random_state(model: mujoco.MjModel, idx: RobotIndex, seed: int) -> mujoco.MjData:
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(model)
    idx.set_standing(model, d, z=0.34)
    q = rng.normal(size=4) * [1, 0.1, 0.1, 1]
    d.qpos[idx.base_qpos[:3]] += rng.uniform(-1, 1, 3)
    d.qpos[idx.base_qpos[3:]] = q / np.linalg.norm(q)
    d.qvel[idx.base_qvel] = rng.normal(size=6) * 0.5
    d.qpos[idx.leg_qpos] = C.LEG_DEFAULT_Q + rng.uniform(-0.3, 0.3, 12)
    d.qvel[idx.leg_qvel] = rng.normal(size=12)
    d.qpos[idx.arm_qpos] = rng.uniform(C.ARM_Q_LOWER, C.ARM_Q_UPPER)
    mujoco.mj_forward(model, d)
    return d


def test_the_reflected_robot_is_the_mirror_image(robot_model: mujoco.MjModel) -> None:
    """The reflected state puts every leg and the tool where the mirror puts them."""
    idx = RobotIndex.from_model(robot_model)
    d = _random_state(robot_model, idx, 0)
    m = _mirror_state(robot_model, d, idx)
    flip = np.array([1.0, -1.0, 1.0])
    for leg, partner in zip(C.LEG_NAMES, np.array(C.LEG_NAMES)[S.LEG_SWAP], strict=True):
        a = mujoco.mj_name2id(robot_model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot_site")
        b = mujoco.mj_name2id(robot_model, mujoco.mjtObj.mjOBJ_SITE, f"{partner}_foot_site")
        np.testing.assert_allclose(m.site_xpos[b], d.site_xpos[a] * flip, atol=2e-3)
    tool = mujoco.mj_name2id(robot_model, mujoco.mjtObj.mjOBJ_SITE, C.TOOL_SITE)
    np.testing.assert_allclose(m.site_xpos[tool], d.site_xpos[tool] * flip, atol=2e-3)
    R, Rm = (quat_to_mat(x.qpos[None, idx.base_qpos[3:]])[0] for x in (d, m))
    np.testing.assert_allclose(Rm, np.diag(flip) @ R @ np.diag(flip), atol=1e-9)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_reflected_robot_observes_the_mirrored_observation(
    robot_model: mujoco.MjModel, seed: int
) -> None:
    idx = RobotIndex.from_model(robot_model)
    d = _random_state(robot_model, idx, seed)
    m = _mirror_state(robot_model, d, idx)
    pol, pol_m = (LocomotionPolicy(robot_model, idx) for _ in range(2))
    rng = np.random.default_rng(seed)
    c = BaseCommand(0.3, 0.15, -0.4, -0.05, 0.2)
    pol.set_command(c)
    pol_m.set_command(BaseCommand(c.vx, -c.vy, -c.wz, c.height, c.pitch))
    pol.action = rng.normal(size=(1, 12)).astype(np.float32)
    pol_m.action = S.mirror_actions(torch.from_numpy(pol.action)).numpy()
    pol.t = 1.234
    pol_m.t = pol.t + 0.5 / pol.cfg.gait.step_frequency  # the mirrored trot, half a cycle on
    obs, obs_m = pol.observe(d), pol_m.observe(m)
    mirrored = S.mirror_obs(TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[1]))
    np.testing.assert_allclose(mirrored["policy"].numpy(), obs_m, atol=1e-5)


def test_mirroring_twice_is_the_identity_and_augment_appends_the_mirror() -> None:
    g = torch.Generator().manual_seed(0)
    obs = TensorDict(
        {
            "policy": torch.randn(7, 5 * FRAME_DIM + ARM_DIM, generator=g),
            "critic": torch.randn(7, CRITIC_DIM, generator=g),
        },
        batch_size=[7],
    )
    act = torch.randn(7, 12, generator=g)
    twice = S.mirror_obs(S.mirror_obs(obs))
    for k in ("policy", "critic"):
        torch.testing.assert_close(twice[k], obs[k])
        assert not torch.allclose(S.mirror_obs(obs)[k], obs[k])
    torch.testing.assert_close(S.mirror_actions(S.mirror_actions(act)), act)
    obs_aug, act_aug = S.augment(obs=obs, actions=act)
    assert obs_aug is not None and act_aug is not None
    assert obs_aug.batch_size[0] == 14 and act_aug.shape == (14, 12)
    torch.testing.assert_close(obs_aug["critic"][7:], S.mirror_obs(obs)["critic"])
    torch.testing.assert_close(act_aug[:7], act)
    assert S.augment(obs=None, actions=act)[0] is None
    with pytest.raises(ValueError, match="cannot mirror 11 values: expected 12"):
        S.mirror_actions(torch.zeros(3, 11))


def _linear_policy(seed: int, n_obs: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random linear policy A (12, D), its mirror-symmetric part (P_act A_sym P_obs = A_sym)
    and n_obs random actor observations, for a 5-frame history."""
    dim = 5 * FRAME_DIM + ARM_DIM
    perm, sign = S.actor_map(5)
    P_obs = np.eye(dim)[perm] * sign[:, None]
    P_act = np.eye(12)[S.ACTION_PERM] * S.ACTION_SIGN[:, None]
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(12, dim)) * 0.1
    return A, 0.5 * (A + P_act @ A @ P_obs), rng.normal(size=(n_obs, dim)).astype(np.float32)


def test_mirror_error_is_zero_for_a_mirror_symmetric_policy_only() -> None:
    A, A_sym, obs = _linear_policy(0, 64)
    assert S.mirror_error(lambda o: o @ A_sym.T, obs) < 1e-5
    assert S.mirror_error(lambda o: o @ A.T, obs) > 0.1


def test_training_with_mirror_augmentation_logs_the_mirror_loss(tmp_path) -> None:
    import shutil

    import yaml
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR
    from binwalker.locomotion.train import EXPORT_CHECKPOINT, symmetry_cfg, train

    shipped = tmp_path / "shipped"
    shutil.copytree(DEFAULT_POLICY_DIR, shipped, ignore=shutil.ignore_patterns(EXPORT_CHECKPOINT))
    small = {"num_envs": 8, "randomization.num_model_variants": 2}
    run = tmp_path / "run"
    train(run, 2, init_from=shipped, critic_warmup=1, env_overrides=small, symmetry="augment")
    cfg = yaml.safe_load((run / "config.yaml").read_text())["ppo"]["algorithm"]["symmetry_cfg"]
    assert cfg["use_data_augmentation"] and not cfg["use_mirror_loss"]
    logged = EventAccumulator(str(run)).Reload().Scalars("Loss/symmetry")
    assert logged and all(np.isfinite(e.value) and e.value > 0 for e in logged)
    assert symmetry_cfg("mirror-loss", 0.5)["mirror_loss_coeff"] == 0.5
    with pytest.raises(ValueError, match="symmetry 'both' unknown"):
        symmetry_cfg("both")


@pytest.fixture(scope="module")
def plain_network(
    tmp_path_factory: pytest.TempPathFactory, shipped_network_checkpoint: Path
) -> Path:
    """The shipped policy's network as trained (`binwalker export --plain`): the shipped
    policy is its symmetric part."""
    from binwalker.locomotion.export import export_policy

    ckpt = shipped_network_checkpoint
    out = tmp_path_factory.mktemp("plain")
    info = export_policy(ckpt, ckpt.parent, out, symmetric=False)
    assert info["actor_class"] == "MLPModel" and info["onnx_vs_torch_max_abs_err"] <= 1e-5
    assert info["trained_actor_class"] != "MLPModel"  # the shipped config names the symmetric
    return out


def test_evaluation_reports_the_policy_mirror_error_and_the_side_of_each_fall() -> None:
    from binwalker.locomotion.evaluate import EvalConfig, evaluate, falls_by_side

    events = [{"roll": -1.02}, {"roll": 1.4}, {"roll": -2.9}, {"roll": 0.3}]
    assert falls_by_side(events) == {"left": 2, "right": 1, "other": 1}
    r = evaluate(EvalConfig(episodes=1, episode_s=2.0))
    assert r["falls_by_side"] == {"left": 0, "right": 0, "other": 0}
    assert r["mirror_samples"] == 10
    # in action units; the shipped policy is symmetric (its network is not: the next test)
    assert 0.0 <= r["mirror_error"] < 1e-5


def test_the_symmetrized_policy_is_the_symmetric_part_of_the_policy() -> None:
    A, A_sym, obs = _linear_policy(1, 16)
    np.testing.assert_allclose(S.symmetrized(lambda o: o @ A.T, obs), obs @ A_sym.T, atol=1e-5)
    np.testing.assert_allclose(S.mirror_obs_array(S.mirror_obs_array(obs)), obs)
    with pytest.raises(ValueError, match="cannot mirror 295 values: expected 238"):
        S.mirror_obs_array(obs[:, :295])


def test_the_shipped_policy_is_its_networks_symmetric_part_and_walks(
    robot_model: mujoco.MjModel, plain_network: Path
) -> None:
    from binwalker.locomotion.evaluate import EvalConfig, evaluate

    idx = RobotIndex.from_model(robot_model)
    shipped, net, sym = (
        LocomotionPolicy(robot_model, idx),
        LocomotionPolicy(robot_model, idx, plain_network),
        LocomotionPolicy(robot_model, idx, plain_network, symmetrize=True),
    )
    obs = np.concatenate([net.observe(_random_state(robot_model, idx, s)) for s in range(4)])
    assert S.mirror_error(shipped.act, obs) < 1e-5 < 0.1 < S.mirror_error(net.act, obs)
    assert S.mirror_error(sym.act, obs) < 1e-5
    np.testing.assert_allclose(shipped.act(obs), sym.act(obs), atol=1e-5)
    assert np.abs(shipped.act(obs) - net.act(obs)).max() > 0.05
    # symmetrizing a symmetric policy changes nothing
    again = LocomotionPolicy(robot_model, idx, symmetrize=True)
    np.testing.assert_allclose(again.act(obs), shipped.act(obs), atol=1e-5)
    # `binwalker export --symmetric` of the network gives the shipped policy back
    from binwalker.locomotion.export import export_policy
    from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR
    from binwalker.locomotion.train import EXPORT_CHECKPOINT

    ckpt = plain_network / EXPORT_CHECKPOINT  # an export is a run folder for another export
    info = export_policy(ckpt, plain_network, plain_network / "sym", symmetric=True)
    assert info["actor_class"] == SYMMETRIC_ACTOR and info["trained_actor_class"] == "MLPModel"
    remade = LocomotionPolicy(robot_model, idx, plain_network / "sym")
    np.testing.assert_allclose(remade.act(obs), shipped.act(obs), atol=1e-5)
    with pytest.raises(ValueError, match="export into the run folder itself"):
        export_policy(ckpt, plain_network, plain_network, symmetric=True)
    r = evaluate(EvalConfig(episodes=1, episode_s=3.0))
    assert not r["symmetrize"] and r["falls"] == 0 and r["mirror_error"] < 1e-5
    assert r["rmse"]["vx"] < 0.3


def test_a_symmetric_actor_mirrors_exactly_trains_exports_and_imports(
    tmp_path, robot_model: mujoco.MjModel
) -> None:
    """`--symmetry actor`: the actor is symmetric whatever its weights; it starts as the
    symmetric part of the imported actor, exports as one (ONNX = torch), and its export seeds
    a plain run again (the mirror maps are not weights)."""
    import shutil

    import yaml

    from binwalker.locomotion.export import export_policy
    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR
    from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR
    from binwalker.locomotion.train import EXPORT_CHECKPOINT, train

    shipped = tmp_path / "shipped"
    shutil.copytree(DEFAULT_POLICY_DIR, shipped, ignore=shutil.ignore_patterns(EXPORT_CHECKPOINT))
    small = {"num_envs": 8, "randomization.num_model_variants": 2}
    run = tmp_path / "run"
    train(
        run,
        2,
        init_from=shipped,
        critic_warmup=1,
        env_overrides=small,
        symmetry="actor",
        ppo_overrides={"save_interval": 1},
    )
    cfg = yaml.safe_load((run / "config.yaml").read_text())["ppo"]
    assert cfg["actor"]["class_name"] == SYMMETRIC_ACTOR and "symmetry_cfg" not in cfg["algorithm"]
    ckpts = sorted(run.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    first, last = tmp_path / "first", tmp_path / "last"
    assert export_policy(ckpts[0], run, first)["onnx_vs_torch_max_abs_err"] <= 1e-5
    assert export_policy(ckpts[-1], run, last)["onnx_vs_torch_max_abs_err"] <= 1e-5
    idx = RobotIndex.from_model(robot_model)
    obs = np.concatenate(
        [
            LocomotionPolicy(robot_model, idx).observe(_random_state(robot_model, idx, s))
            for s in range(4)
        ]
    )
    sym_shipped = LocomotionPolicy(robot_model, idx, symmetrize=True)
    at_start = LocomotionPolicy(robot_model, idx, first)
    np.testing.assert_allclose(at_start.act(obs), sym_shipped.act(obs), atol=1e-5)
    trained = LocomotionPolicy(robot_model, idx, last)
    assert S.mirror_error(trained.act, obs) < 1e-5
    from binwalker.locomotion.config import make_ppo_cfg
    from binwalker.locomotion.symmetric_model import SymmetricMLPModel

    actor_cfg = {k: v for k, v in make_ppo_cfg()["actor"].items() if k != "class_name"}
    with pytest.raises(ValueError, match="no actor observation is 100 values wide"):
        SymmetricMLPModel(
            TensorDict({"policy": torch.zeros(1, 100)}, batch_size=[1]),
            {"actor": ["policy"]},
            "actor",
            12,
            **actor_cfg,
        )
    plain = tmp_path / "plain"
    shutil.copytree(last, tmp_path / "seed", ignore=shutil.ignore_patterns(EXPORT_CHECKPOINT))
    train(plain, 1, init_from=tmp_path / "seed", critic_warmup=1, env_overrides=small)
    assert (plain / "config.yaml").is_file() and list(plain.glob("model_*.pt"))
