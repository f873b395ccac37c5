"""External-force estimation from joint torques: NDOB (paper sec. 3.2), momentum observer.

obs = make_observer(cfg, robot_est, dt_s, friction_est)
est = obs.update(reading)        # ForceEstimate: f_world_n, f_deadbanded_n, tau_d_nm
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "ForceEstimate": "wmm_qp.estimation.base",
        "ForceObserver": "wmm_qp.estimation.base",
        "deadband": "wmm_qp.estimation.axis_deadband",
        "Deadband": "wmm_qp.estimation.axis_deadband",
        "Tare": "wmm_qp.estimation.tare",
        "ObserverConfig": "wmm_qp.estimation.config",
        "OBSERVERS": "wmm_qp.estimation.config",
        "MomentumObserver": "wmm_qp.estimation.momentum",
        "Ndob": "wmm_qp.estimation.ndob",
        "ndob_poles": "wmm_qp.estimation.ndob",
        "make_observer": "wmm_qp.estimation.factory",
    },
)
