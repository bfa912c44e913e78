"""Physics on MuJoCo Warp: the training env's robots stepped as one batch of worlds.

`WarpRollout` stands in for `mujoco.rollout.Rollout` in `LocomotionEnv._simulate`: the same
compiled model, each robot on its model variant (the variants' randomised fields, those that
differ from the base model, become per-world fields of one `mujoco_warp.Model`), the same full
physics state vector in and out (`mujoco.mjtState.mjSTATE_FULLPHYSICS`, as `mj_getState` lays
it out) and the sensor readings of every physics step. Observations, rewards and commands stay
the env's own code, so both backends train on the same terms.

MuJoCo Warp computes in float32 (MuJoCo in float64) and solves contacts its own way, so the two
backends agree to a tolerance, not bit for bit (`tests/test_locomotion_warp.py` states it).
It runs on an NVIDIA GPU, or on the CPU for development and tests (`device="cpu"`). Optional:
`pip install binwalker[warp]` (`mujoco-warp` of the release matching `mujoco`, and
`warp-lang`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

BACKENDS = ("rollout", "warp")
# fields the env's model variants may randomise (`locomotion.model.make_variants`); any of
# them that differs between the variants and the base model is batched per world
VARIANT_FIELDS = (
    "geom_friction",
    "body_mass",
    "body_inertia",
    "dof_frictionloss",
    "actuator_gainprm",
    "actuator_biasprm",
)
STATE_SPEC = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
# MuJoCo Warp's overflow flags that mean an allocation was too small (contacts or constraint
# rows dropped); its solver iteration limits are not errors, as in MuJoCo
CAPACITY_FLAGS = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD", "HFIELD")


def import_warp() -> tuple[Any, Any]:
    """(warp, mujoco_warp), or an ImportError that says how to install them."""
    try:
        import warp

        warp.config.log_level = warp.LOG_WARNING  # no line per kernel loaded
        import mujoco_warp
    except ImportError as exc:
        raise ImportError(
            f"the warp backend needs MuJoCo Warp ({exc}): pip install 'binwalker[warp]'"
            f" (mujoco-warp=={mujoco.__version__} and warp-lang)"
        ) from exc
    return warp, mujoco_warp


def check_backend(name: str) -> str:
    if name not in BACKENDS:
        raise ValueError(f"physics backend {name!r} unknown; expected one of {list(BACKENDS)}")
    return name


def warp_rollout_for(
    cfg: Any, model: mujoco.MjModel, variants: Sequence[mujoco.MjModel]
) -> WarpRollout | None:
    """The env's MuJoCo Warp stepper when `cfg.backend` (a `LocomotionEnvConfig`) is "warp",
    None for "rollout"; ValueError for another name."""
    if check_backend(cfg.backend) == "rollout":
        return None
    return WarpRollout(
        model, variants, cfg.num_envs, cfg.warp_device, cfg.warp_nconmax, cfg.warp_njmax
    )


def _device_name(wp: Any, device: str) -> str:
    """`device`, or for "auto" this process's GPU (`cuda:LOCAL_RANK` under torchrun) when
    there is one, else the CPU."""
    if device != "auto":
        return device
    if wp.get_cuda_device_count() > 0:
        return f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}"
    return "cpu"


def _varied_fields(base: mujoco.MjModel, variants: Sequence[mujoco.MjModel]) -> list[str]:
    return [
        f
        for f in VARIANT_FIELDS
        if any(not np.array_equal(getattr(v, f), getattr(base, f)) for v in variants)
    ]


class WarpRollout:
    """`nworld` robots on MuJoCo Warp; `rollout(variant_of, state, control, nstep)` mirrors
    `mujoco.rollout.Rollout.rollout` for the env: state (N, nstate) float64, control
    (N, nstep, nu) held by the env constant over the steps, returns (state after the last
    step (N, nstate), sensor data of each step (N, nstep, nsensordata)).

    nconmax: contacts allocated per world; njmax: constraint rows per world. A step that
    needs more raises RuntimeError naming the setting to raise (MuJoCo Warp drops the rest).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        variants: Sequence[mujoco.MjModel],
        nworld: int,
        device: str = "auto",
        nconmax: int = 48,
        njmax: int = 192,
    ) -> None:
        wp, mjw = import_warp()
        self.wp, self.mjw = wp, mjw
        self.device = wp.get_device(_device_name(wp, device))
        self.model, self.variants, self.nworld = model, list(variants), int(nworld)
        self.nconmax, self.njmax = int(nconmax), int(njmax)
        self.fields = _varied_fields(model, self.variants)
        self.nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model, batch_sizes={f: self.nworld for f in self.fields})
            self.m.opt.warn_overflow = 0  # overflow is checked after each rollout instead
            self.d = mjw.make_data(model, nworld=self.nworld, nconmax=nconmax, njmax=njmax)
            self._state = wp.zeros((self.nworld, self.nstate), dtype=float)
        # each batched field's value per variant, (nvariant, ...) float32: gathered per world
        self._tables = {
            f: np.stack([getattr(v, f) for v in self.variants]).astype(np.float32)
            for f in self.fields
        }
        self._sens: Any = None
        self._variant_of: np.ndarray | None = None
        self._record = _record_kernel(wp)

    def _set_variants(self, variant_of: np.ndarray) -> None:
        if self._variant_of is not None and np.array_equal(variant_of, self._variant_of):
            return
        for name, table in self._tables.items():
            getattr(self.m, name).assign(table[variant_of])
        self._variant_of = variant_of.copy()

    def _sensor_buffer(self, nstep: int) -> Any:
        nsens = max(1, self.model.nsensordata)
        if self._sens is None or self._sens.shape[1] != nstep:
            with self.wp.ScopedDevice(self.device):
                self._sens = self.wp.zeros((self.nworld, nstep, nsens), dtype=float)
        return self._sens

    def rollout(
        self, variant_of: np.ndarray, state: np.ndarray, control: np.ndarray, nstep: int
    ) -> tuple[np.ndarray, np.ndarray]:
        wp, mjw = self.wp, self.mjw
        if state.shape != (self.nworld, self.nstate):
            raise ValueError(f"state {state.shape}, expected {(self.nworld, self.nstate)}")
        self._set_variants(np.asarray(variant_of))
        sens = self._sensor_buffer(nstep)
        with wp.ScopedDevice(self.device):
            self.d.overflow.zero_()
            self._state.assign(state.astype(np.float32))
            mjw.set_state(self.m, self.d, self._state, STATE_SPEC)
            self.d.ctrl.assign(control[:, 0].astype(np.float32))
            for k in range(nstep):
                mjw.step(self.m, self.d)
                if self.model.nsensordata:
                    wp.launch(
                        self._record,
                        dim=(self.nworld, self.model.nsensordata),
                        inputs=[self.d.sensordata, sens, k],
                    )
            mjw.get_state(self.m, self.d, self._state, STATE_SPEC)
            self._check_overflow()
            out = self._state.numpy().astype(np.float64)
            readings = sens.numpy()[:, :, : self.model.nsensordata].astype(np.float64)
        return out, readings

    def _check_overflow(self) -> None:
        flags = int(np.bitwise_or.reduce(self.d.overflow.numpy())) if self.nworld else 0
        full = [f for f in self.mjw.OverflowType if f.name in CAPACITY_FLAGS and flags & f]
        if full:
            names = [f.name for f in full]
            raise RuntimeError(
                f"MuJoCo Warp ran out of room ({', '.join(names)}): raise warp_njmax"
                f" ({self.njmax} constraint rows per world) or warp_nconmax ({self.nconmax}"
                " contacts per world), e.g. --env warp_njmax=384"
            )


def _record_kernel(wp: Any) -> Any:
    """dst[world, k, i] = src[world, i]: one physics step's sensor data into the rollout's."""

    @wp.kernel
    def record(src: wp.array2d(dtype=float), dst: wp.array3d(dtype=float), k: int):  # type: ignore[valid-type]
        w, i = wp.tid()
        dst[w, k, i] = src[w, i]

    return record
