"""wmm_qp: admittance control of a wheeled mobile manipulator used as a smart cane.

The packages: ``control`` (the stack, its controllers and QP backends, FEAE, admittance,
reference), ``estimation`` (force observers), ``robot`` (model, base, friction, the
robot interface), ``sim`` (the MuJoCo plant, realism, forces), ``runtime`` (the tick and
the run), ``records`` (run log, recordings, metrics, figures), ``apps`` (command line,
bench, campaign, reproduction), ``testing`` (what users' tests use).

The names below are imported when first used, so ``import wmm_qp`` loads nothing heavy.
"""

from wmm_qp.lazy import lazy

__version__ = "0.1.0"

__getattr__, __all__ = lazy(
    __name__,
    {
        "WmmError": "wmm_qp.errors",
        "RobotFileError": "wmm_qp.errors",
        "TaskFileError": "wmm_qp.errors",
        "SolverError": "wmm_qp.errors",
        "UnknownChoiceError": "wmm_qp.errors",
        "DEFAULT_ROBOT": "wmm_qp.paths",
        "RobotModel": "wmm_qp.robot",
        "RobotParams": "wmm_qp.robot",
        "load_robot": "wmm_qp.robot",
        "Task": "wmm_qp.task",
        "load_task": "wmm_qp.task",
        "run_task": "wmm_qp.runtime",
        "RunResult": "wmm_qp.runtime",
        "inspect_recording": "wmm_qp.records.inspection",
    },
)
