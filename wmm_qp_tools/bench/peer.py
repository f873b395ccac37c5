"""The peer environment (PlaCo): made with ``python -m venv`` and pip, its process, and
its commands against ours."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp_tools.bench.candidates import Candidate, mink_params

PEER_PACKAGES = ("placo", "mink", "daqp", "qpsolvers", "mujoco")


def ensure_peer_env(path: Path, python: str, say: Callable[[str], None]) -> Path:
    """The peer environment's interpreter, the environment created first if it is not
    there (``python -m venv``, then pip: PlaCo, and mink, daqp, qpsolvers and mujoco at
    this environment's versions, so that mink is the same yardstick in both)."""
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    from wmm_qp.errors import WmmError

    exe = path / "bin" / "python"
    if exe.is_file():
        return exe
    pins = []
    for pkg in PEER_PACKAGES:
        try:
            pins.append(f"{pkg}=={version(pkg)}" if pkg != "placo" else pkg)
        except PackageNotFoundError:
            pins.append(pkg)
    say(f"creating the peer environment {path} ({python}; {' '.join(pins)})")
    for cmd in ([python, "-m", "venv", str(path)], [str(exe), "-m", "pip", "install", *pins]):
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise WmmError(f"--peer-env: cannot run {cmd[0]}: {exc}") from None
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or [""]
            raise WmmError(f"--peer-env: {' '.join(cmd[:3])} failed: {tail[0]}")
    return exe


class PeerProcess:
    """The script ``peer_script.py`` running in the peer environment on the bench's
    problem; one command at a time (the bench waits for each answer)."""

    def __init__(self, exe: Path, problem: Path) -> None:
        import subprocess

        from wmm_qp_tools.bench import peer_script

        self.proc = subprocess.Popen(
            [str(exe), peer_script.__file__, str(problem)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def ask(self, line: str) -> dict:
        import json

        from wmm_qp.errors import WmmError

        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise WmmError(f"the peer process ended (exit {self.proc.wait()}) on {line!r}")
        out = json.loads(answer)
        if "error" in out:
            raise WmmError(f"the peer process: {out['error']}")
        return out

    def close(self) -> None:
        import subprocess

        if self.proc.poll() is None:
            try:  # "quit" has no answer: the script ends
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except (OSError, ValueError):  # it is gone already
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class RemoteTick(Candidate):
    """A tick timed in the peer process (``pass NAME N``): a whole pass at once."""

    def __init__(self, name, group, peer: PeerProcess, remote_name: str) -> None:
        super().__init__(name, group)
        self.peer, self.remote_name = peer, remote_name
        self.failures = 0

    def remote_pass(self, n: int) -> list[int]:
        answer = self.peer.ask(f"pass {self.remote_name} {n}")
        self.failures = answer["failures"][self.remote_name]
        return answer["ns"]

    def reset_counts(self) -> None:
        super().reset_counts()
        self._failures_before = self.failures

    def extra(self) -> dict[str, Any]:
        return {"failures": self.failures - getattr(self, "_failures_before", 0)}


def peer_problem_file(path: Path, robot, targets) -> dict[str, np.ndarray]:
    """Write the peers' problem (``peer_script.write_problem``); returns its ticks."""
    from wmm_qp.control.objectives import EndEffectorVelocity
    from wmm_qp_tools.bench.peer_script import write_problem

    reference = EndEffectorVelocity(robot)  # as PeerProblem's

    def twist(q, x_d, R_d):
        reference.set_target(x_d, R_d)
        return reference.twist_at(*robot.fk(q))

    ticks = {
        "q": np.array([q for q, _ in targets]),
        "x_d": np.array([x for _, (x, _) in targets]),
        "R_d": np.array([R for _, (_, R) in targets]),
        "dx_r": np.array([twist(q, x, R) for q, (x, R) in targets]),
    }
    params = mink_params(robot, "daqp")
    write_problem(path, str(robot.params.mjcf_path), robot.params.ee_frame, robot.q0, ticks, params)
    return ticks


def compare_commands(ours: list, theirs: list) -> dict[str, Any]:
    """How far the peer's dq is from ours, tick by tick: the median and max of
    |dq_peer - dq_ours| / max(|dq_ours|, 1e-9) (inf-norms), and how many ticks agree to
    1e-6 relative; ticks where either has no solution are counted apart."""
    rel, missing = [], 0
    for a, b in zip(ours, theirs, strict=True):
        if a is None or b is None:
            missing += 1
            continue
        a, b = np.asarray(a, float), np.asarray(b, float)
        rel.append(float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(a))), 1e-9)))
    r = np.asarray(rel)
    return {
        "ticks": len(ours),
        "compared": int(r.size),
        "no_solution": missing,
        "median_rel": float(np.median(r)) if r.size else float("nan"),
        "max_rel": float(np.max(r)) if r.size else float("nan"),
        "within_1e-6": int(np.count_nonzero(r <= 1e-6)),
    }
