"""The robot's numbers as its robot file (TOML) gives them: the model file, the joints,
the limits, the base's geometry and the named configurations. Reading them loads no
model (:mod:`wmm_qp.robot.model` loads MuJoCo and pinocchio from the model file)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmm_qp import tomlfile
from wmm_qp.errors import RobotFileError
from wmm_qp.paths import DEFAULT_ROBOT

N_BASE = 3
N_ARM = 7
N_WHEELS = 4


MAX_ROBOT_FILE_BYTES = 1_000_000  # ours is 4 kB


@dataclass(frozen=True)
class RobotParams:
    """The robot's numbers, read from a robot TOML file (see robots/wmm_gen3.toml)."""

    path: Path
    mjcf_path: Path
    ee_frame: str
    handle_body: str
    base_joints: tuple[str, ...]
    arm_joints: tuple[str, ...]
    q0: np.ndarray
    tau_lim_nm: np.ndarray
    tau_lim_hw_nm: np.ndarray
    w_tau: np.ndarray
    dq_max_rad_s: np.ndarray
    ddq_max_rad_s2: np.ndarray
    #: [arm] rated_support_load_n: the downward load (N) the arm must always be able to
    #: carry at the handle (constraints/load_envelope.py); a task's forces beyond a
    #: multiple of it are refused (wmm_qp.task.OVERLOAD_FACTOR)
    rated_support_load_n: float
    wheel_radius_m: float
    l1_m: float
    l2_m: float
    wheel_speed_max_rad_s: float
    wheel_accel_max_rad_s2: float
    configurations: dict[str, np.ndarray] = field(default_factory=dict)
    #: [collision]: geoms kept clear of obstacles, and self-collision pairs (geom names)
    collision_geoms: tuple[str, ...] = ()
    self_pairs: tuple[tuple[str, str], ...] = ()

    @classmethod
    def load(cls, path: str | Path = DEFAULT_ROBOT) -> RobotParams:
        path = Path(path)
        try:
            if not path.is_file():
                raise RobotFileError(path, "robot file not found")
            if path.stat().st_size > MAX_ROBOT_FILE_BYTES:
                limit = f"more than a robot file's {MAX_ROBOT_FILE_BYTES:,} bytes"
                raise RobotFileError(path, limit)
            data = tomlfile.loads(path.read_text())
        except (tomlfile.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise RobotFileError(path, f"not valid TOML: {exc}") from exc
        except OSError as exc:  # a name too long, no permission
            raise RobotFileError(path, f"cannot read it: {exc.strerror or exc}") from exc
        try:
            model, arm, base = data["model"], data["arm"], data["base"]
            collision = data.get("collision", {})
            configurations = {
                name: np.asarray(value, dtype=float)
                for name, value in data.get("configurations", {}).items()
            }
            params = cls(
                path=path,
                mjcf_path=(path.parent / model["mjcf"]).resolve(),
                ee_frame=str(model["ee_frame"]),
                handle_body=str(model["handle_body"]),
                base_joints=tuple(model["base_joints"]),
                arm_joints=tuple(model["arm_joints"]),
                q0=configurations["q0"],
                tau_lim_nm=np.asarray(arm["tau_lim_nm"], dtype=float),
                tau_lim_hw_nm=np.asarray(arm["tau_lim_hw_nm"], dtype=float),
                w_tau=np.asarray(arm["w_tau"], dtype=float),
                dq_max_rad_s=np.asarray(arm["dq_max_rad_s"], dtype=float),
                ddq_max_rad_s2=np.asarray(arm["ddq_max_rad_s2"], dtype=float),
                rated_support_load_n=float(arm["rated_support_load_n"]),
                wheel_radius_m=float(base["wheel_radius_m"]),
                l1_m=float(base["l1_m"]),
                l2_m=float(base["l2_m"]),
                wheel_speed_max_rad_s=float(base["wheel_speed_max_rad_s"]),
                wheel_accel_max_rad_s2=float(base["wheel_accel_max_rad_s2"]),
                configurations=configurations,
                collision_geoms=tuple(str(g) for g in collision.get("geoms", ())),
                self_pairs=tuple((str(a), str(b)) for a, b in collision.get("self_pairs", ())),
            )
        except KeyError as exc:
            raise RobotFileError(path, f"missing key {exc.args[0]!r}") from exc
        except AttributeError as exc:
            raise RobotFileError(path, f"malformed table: {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise RobotFileError(path, f"bad value: {exc}") from exc
        params._validate()
        return params

    def configuration(self, name: str) -> np.ndarray:
        """A named configuration of the robot file (a copy)."""
        if name not in self.configurations:
            from wmm_qp.errors import UnknownChoiceError

            raise UnknownChoiceError("configuration", name, list(self.configurations))
        return self.configurations[name].copy()

    def _validate(self) -> None:
        shapes = {
            **{f"configurations.{k}": (v, N_BASE + N_ARM) for k, v in self.configurations.items()},
            "arm.tau_lim_nm": (self.tau_lim_nm, N_ARM),
            "arm.tau_lim_hw_nm": (self.tau_lim_hw_nm, N_ARM),
            "arm.w_tau": (self.w_tau, N_ARM),
            "arm.dq_max_rad_s": (self.dq_max_rad_s, N_ARM),
            "arm.ddq_max_rad_s2": (self.ddq_max_rad_s2, N_ARM),
        }
        for key, (arr, n) in shapes.items():
            if arr.shape != (n,):
                raise RobotFileError(self.path, f"{key} must have {n} entries, has {arr.size}")
            if not np.all(np.isfinite(arr)):
                raise RobotFileError(self.path, f"{key} must be finite")
        positive_arm = ("arm.tau_lim_nm", "arm.tau_lim_hw_nm", "arm.w_tau", "arm.dq_max_rad_s",
                        "arm.ddq_max_rad_s2")  # fmt: skip
        for key in positive_arm:
            if np.any(shapes[key][0] <= 0):
                raise RobotFileError(self.path, f"{key} must be positive")
        if len(self.base_joints) != N_BASE or len(self.arm_joints) != N_ARM:
            raise RobotFileError(self.path, "model needs 3 base joints and 7 arm joints")
        positive = ("wheel_radius_m", "l1_m", "l2_m", "wheel_speed_max_rad_s")
        for key in (*positive, "wheel_accel_max_rad_s2"):
            value = getattr(self, key)
            if not np.isfinite(value) or value <= 0:
                raise RobotFileError(self.path, f"base.{key} must be positive and finite")
        rated = self.rated_support_load_n
        if not (np.isfinite(rated) and 0 < rated <= 1e4):
            raise RobotFileError(self.path, "arm.rated_support_load_n must be in (0, 1e4] N")
        if not self.mjcf_path.is_file():
            raise RobotFileError(self.mjcf_path, "model file not found")
