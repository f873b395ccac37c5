"""The paper's experiments: a shipped task file each, with the overrides that make it the
paper's run."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from wmm_qp.paths import TASKS_DIR
from wmm_qp.task import Task, load_task


@dataclass(frozen=True)
class Experiment:
    """One run: a task file and the overrides that make it the paper's experiment."""

    key: str
    task_file: str
    what: str
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)


PINV = {"controller": {"kind": "pinv"}}
EXPERIMENTS = (
    Experiment("feae_pinv", "feae_reconfiguration.toml", "FEAE, paper's projector", PINV),
    Experiment("feae_hqp", "feae_reconfiguration.toml", "FEAE, hierarchical QP"),
    Experiment("force_ndob", "force_estimation.toml", "force estimation, NDOB, knobs on"),
    Experiment(
        "force_ndob_perfect",
        "force_estimation.toml",
        "force estimation, perfect model",
        {"realism": "perfect"},
    ),
    Experiment(
        "force_momentum",
        "force_estimation.toml",
        "force estimation, momentum observer",
        {"observer": {"kind": "momentum"}},
    ),
    Experiment("adm_no_feae_pinv", "admittance_no_feae.toml", "admittance without FEAE, eq. 2"),
    Experiment(
        "adm_feae_pinv", "admittance_feae.toml", "admittance with FEAE, eq. 2 + eq. 30", PINV
    ),
    Experiment("adm_feae_hqp", "admittance_feae.toml", "admittance with FEAE, hierarchical QP"),
    Experiment("payload30_pinv", "payload_30n_from_q0.toml", "30 N from q0, eq. 2", PINV),
    Experiment("payload30_hqp", "payload_30n_from_q0.toml", "30 N from q0, hierarchical QP"),
)


def task_for(exp: Experiment) -> Task:
    """The experiment's task: its file with its overrides (``realism = "perfect"``: the
    file's realism knobs all off)."""
    task = load_task(TASKS_DIR / exp.task_file)
    overrides = dict(exp.overrides)
    if overrides.get("realism") == "perfect":
        perfect = dataclasses.asdict(task.realism.perfect())
        overrides["realism"] = {
            k: list(v) if isinstance(v, tuple) else v for k, v in perfect.items()
        }
    return task.with_overrides(**overrides) if overrides else task
