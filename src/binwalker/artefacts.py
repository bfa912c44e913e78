"""Trained artefacts checked on load: a locomotion policy folder and a detector folder.

Both are verified before any scene is built: the files are present and not empty, the
config parses (strict YAML) and names what the loader needs, the ONNX file loads in
onnxruntime, and its input and output shapes match the config. Every failure is an
`ArtefactError` naming the file and what is expected, never a traceback from deep inside
onnxruntime or a scene already half built.

Only ONNX graphs and YAML are read here: no pickle is ever loaded from a user's folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from binwalker import strict_yaml
from binwalker.errors import UserError

POLICY_FILES = ("policy.onnx", "config.yaml")
NUM_LEG_ACTIONS = 12
# YOLO-seg output0 rows: 4 box coordinates + one score per class + 32 mask coefficients
YOLO_BOX_ROWS, YOLO_MASK_COEFFS = 4, 32


class ArtefactError(UserError):
    """A missing, empty or corrupt artefact: the message names the file."""


@dataclass(frozen=True)
class PolicyFiles:
    """A verified policy folder: its ONNX file, config data and observation width."""

    onnx: Path
    config: Path
    config_data: dict[str, Any]
    obs_dim: int
    session: Any  # the onnxruntime.InferenceSession that was checked


@dataclass(frozen=True)
class DetectorFiles:
    """A verified detector folder: its ONNX file and config data."""

    onnx: Path
    config: Path
    config_data: dict[str, Any]
    session: Any  # the onnxruntime.InferenceSession that was checked


def _file(path: Path, what: str) -> Path:
    if not path.exists():
        raise ArtefactError(f"{what} {path}: not found")
    if not path.is_file():
        raise ArtefactError(f"{what} {path}: not a file")
    if path.stat().st_size == 0:
        raise ArtefactError(f"{what} {path}: empty file")
    return path


def _folder(path: Path, what: str, hint: str) -> Path:
    if not path.exists():
        raise ArtefactError(f"{what} folder {path}: not found ({hint})")
    if not path.is_dir():
        raise ArtefactError(f"{what} folder {path}: not a folder ({hint})")
    return path


def _session(path: Path, what: str, options: Any = None) -> Any:
    import onnxruntime as ort

    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for a bad graph
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
        raise ArtefactError(f"{what} {path}: not a loadable ONNX model ({first})") from None


def _config(path: Path, what: str) -> dict[str, Any]:
    try:
        data = strict_yaml.load_file(path, what=what)
    except strict_yaml.YamlError as exc:
        raise ArtefactError(str(exc)) from None
    if not isinstance(data, dict):
        raise ArtefactError(f"{what} {path}: expected a mapping, got {type(data).__name__}")
    return data


def _dims(shape: list[Any]) -> list[int | None]:
    return [d if isinstance(d, int) else None for d in shape]


def verify_policy_dir(policy_dir: str | Path, session_options: Any = None) -> PolicyFiles:
    """Check a locomotion policy folder (policy.onnx + config.yaml, as `binwalker export`
    writes): the config's env section builds, its deployment section (if any) is valid, and
    the network maps (batch, obs_dim) to (batch, 12) with obs_dim the width the config's
    history implies."""
    from binwalker.locomotion.config import deployment_from, from_dict
    from binwalker.locomotion.observation import actor_obs_dim

    d = _folder(Path(policy_dir), "policy", "expected a folder made by `binwalker export`")
    onnx = _file(d / "policy.onnx", "policy file")
    cfg_path = _file(d / "config.yaml", "policy config")
    data = _config(cfg_path, "policy config")
    if not isinstance(data.get("env"), dict):
        raise ArtefactError(f"policy config {cfg_path}: field `env`: expected a mapping")
    try:
        env = from_dict(data["env"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtefactError(f"policy config {cfg_path}: field `env`: {exc}") from None
    try:
        deployment_from(data)
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtefactError(f"policy config {cfg_path}: field `deployment`: {exc}") from None
    obs_dim = actor_obs_dim(env.history)
    sess = _session(onnx, "policy file", session_options)
    ins, outs = sess.get_inputs(), sess.get_outputs()
    if len(ins) != 1 or len(outs) != 1:
        raise ArtefactError(
            f"policy file {onnx}: expected one input and one output, got {len(ins)} and {len(outs)}"
        )
    got_in, got_out = _dims(ins[0].shape), _dims(outs[0].shape)
    if len(got_in) != 2 or got_in[1] != obs_dim:
        raise ArtefactError(
            f"policy file {onnx}: input shape {ins[0].shape}; expected (batch, {obs_dim}) "
            f"for history {env.history} in {cfg_path.name}"
        )
    if len(got_out) != 2 or got_out[1] != NUM_LEG_ACTIONS:
        raise ArtefactError(
            f"policy file {onnx}: output shape {outs[0].shape}; expected (batch, "
            f"{NUM_LEG_ACTIONS}) leg targets"
        )
    return PolicyFiles(onnx, cfg_path, data, obs_dim, sess)


def verify_detector_dir(detector_dir: str | Path, session_options: Any = None) -> DetectorFiles:
    """Check a detector folder (detector.yaml + the ONNX file it names, as `binwalker train
    detector` writes): classes, input size and thresholds present and sane, and the network
    takes (1, 3, H, W) and returns 4 + classes + 32 rows and 32 mask prototypes."""
    d = _folder(
        Path(detector_dir), "detector", "expected a folder made by `binwalker train detector`"
    )
    cfg_path = _file(d / "detector.yaml", "detector config")
    cfg = _config(cfg_path, "detector config")
    classes = cfg.get("classes")
    if not isinstance(classes, list) or not classes or not all(isinstance(c, str) for c in classes):
        raise ArtefactError(
            f"detector config {cfg_path}: field `classes`: expected a list of names"
        )
    hw = cfg.get("input_hw")
    if not (
        isinstance(hw, list) and len(hw) == 2 and all(isinstance(v, int) and v > 0 for v in hw)
    ):
        raise ArtefactError(
            f"detector config {cfg_path}: field `input_hw`: expected [height, width] in pixels, "
            f"got {hw!r}"
        )
    for key in ("conf_threshold", "iou_threshold"):
        v = cfg.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
            raise ArtefactError(
                f"detector config {cfg_path}: field `{key}`: expected a number in [0, 1], got {v!r}"
            )
    name = cfg.get("onnx")
    if not isinstance(name, str) or not name or Path(name).name != name:
        raise ArtefactError(
            f"detector config {cfg_path}: field `onnx`: expected a file name in {d}, got {name!r}"
        )
    onnx = _file(d / name, "detector file")
    sess = _session(onnx, "detector file", session_options)
    ins, outs = sess.get_inputs(), sess.get_outputs()
    want_in = [1, 3, hw[0], hw[1]]
    if len(ins) != 1 or _dims(ins[0].shape) != want_in:
        raise ArtefactError(
            f"detector file {onnx}: input shape {[i.shape for i in ins]}; expected {want_in} "
            f"(input_hw in {cfg_path.name})"
        )
    rows = YOLO_BOX_ROWS + len(classes) + YOLO_MASK_COEFFS
    shapes = [_dims(o.shape) for o in outs]
    if (
        len(outs) != 2
        or len(shapes[0]) != 3
        or shapes[0][1] != rows
        or shapes[1][1] != YOLO_MASK_COEFFS
    ):
        raise ArtefactError(
            f"detector file {onnx}: output shapes {[o.shape for o in outs]}; expected "
            f"(1, {rows}, N) for {len(classes)} classes and (1, {YOLO_MASK_COEFFS}, h, w) mask "
            "prototypes"
        )
    return DetectorFiles(onnx, cfg_path, cfg, sess)
