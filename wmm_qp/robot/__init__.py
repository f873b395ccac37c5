"""The robot: its model (MuJoCo and pinocchio from one MJCF file), the mecanum base, the
joints' friction model and the interface a robot (simulated or real) offers the loop."""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "DEFAULT_ROBOT": "wmm_qp.paths",
        "ROBOTS_DIR": "wmm_qp.paths",
        "N_ARM": "wmm_qp.robot.params",
        "N_BASE": "wmm_qp.robot.params",
        "N_WHEELS": "wmm_qp.robot.params",
        "RobotModel": "wmm_qp.robot.model",
        "RobotParams": "wmm_qp.robot.params",
        "load_robot": "wmm_qp.robot.model",
    },
)
