"""The reproduction table as data: one :class:`Claim` per row, in the table's order.

A claim names the run it reads (an experiment's key), the paper's value, what it reads
from the run, the rule (as text and as a check) and why it may not be reproduced. Its
``experiment`` is formatted with the run's metrics (``{controller}``, ``{task}``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from wmm_qp.runtime.run import RunResult
from wmm_qp_tools.reproduce import checks as c
from wmm_qp_tools.reproduce import reads as r

B_D_XY_N_S_M = 200.0  # the paper's B_d in x and y (sec. 4.3)


@dataclass(frozen=True)
class Claim:
    """A row of the table: the paper's claim, the run it reads, and the check."""

    run: str
    experiment: str
    quantity: str
    paper: float | None
    read: r.Read
    rule: str
    check: c.Check
    why_not: str | Callable[[RunResult], str] = ""
    unit: str = ""

    def why(self, result: RunResult) -> str:
        """Why the row is not reproduced (its run in hand)."""
        return self.why_not(result) if callable(self.why_not) else self.why_not


def _feae(run: str) -> tuple[Claim, ...]:
    """FEAE reconfiguration (sec. 4.2, Fig. 6)."""
    label = "FEAE reconfiguration ({controller})"
    return (
        Claim(run, label, "H at start", 0.978e-2, r.metric("feae_h_start"), "within 1%",
              c.within(0.01)),
        Claim(run, label, "H at end", 2.012e-2, r.metric("feae_h_end"), ">= 0.0200",
              c.at_least(0.0200), "FEAE stopped short of H = 0.0200"),
        Claim(run, label, "H increase", 105.73, r.feae_gain_pct, "within 5 points",
              c.within_abs(5.0), "", "%"),
        Claim(run, label, "gravity ||W_tau tau|| end / start", 0.59 / 1.39,
              r.metric_ratio("tau_w_norm_end", "tau_w_norm_start"), "within 0.05",
              c.within_abs(0.05)),
        Claim(run, label, "gravity ||W_tau tau|| at start", 1.39, r.metric("tau_w_norm_start"),
              "within 10%", c.within(0.10), r.gravity_start_note, "Nm"),
        Claim(run, label, "end-effector drift", None, r.metric("ee_drift_max_m"), "< 1 mm",
              c.below(1e-3), "the end effector moved", "m"),
        Claim(run, label, "joint-limit violations", None, r.metric("joint_limit_violations"),
              "0", c.zero, "a joint left its range", "ticks"),
    )  # fmt: skip


TABLE_2_MAX_N, TABLE_2_RMS_N = (3.34, 3.02, 4.56), (1.14, 0.91, 1.02)


def _force(run: str, label: str) -> tuple[Claim, ...]:
    """Force estimation (Table 2): max and RMS error per axis, at most the paper's."""
    return tuple(
        Claim(run, label, f"{stat} error {axis}", paper[i], r.metric(key, i), "<= paper",
              c.at_most_paper, "above the paper's error", "N")
        for i, axis in enumerate("xyz")
        for stat, paper, key in (("max", TABLE_2_MAX_N, "force_error_max_n"),
                                 ("RMS", TABLE_2_RMS_N, "force_error_rms_n"))
    )  # fmt: skip


def _speed(run: str, axis: int, force_n: float, paper_cm_s: float | None) -> Claim:
    """Horizontal guidance (sec. 4.3): the steady speed under a push, against the paper's
    or, where the paper gives none, against F / B_d."""
    label = "admittance, {task} ({controller})"
    name = f"{'xy'[axis]} speed under {force_n:g} N"
    target = 100.0 * force_n / B_D_XY_N_S_M
    if paper_cm_s is None:
        return Claim(run, label, name + " (F/B_d)", target, r.speed_cm_s(axis, force_n),
                     "within 5% of F/B_d", c.within(0.05),
                     "the force estimate during the motion is off (friction of creeping"
                     " joints)", "cm/s")  # fmt: skip
    why = (
        f"we follow B_d = {B_D_XY_N_S_M:g} N s/m (F/B_d = {target:.2f} cm/s); the paper's"
        f" {paper_cm_s} cm/s is {100 * (1 - paper_cm_s / target):.0f}% below its own F/B_d"
    )
    return Claim(run, label, name, paper_cm_s, r.speed_cm_s(axis, force_n),
                 "within 5% of the paper", c.within(0.05), why, "cm/s")  # fmt: skip


def _speeds(run: str, paper_y_cm_s: float | None, paper_x_cm_s: float | None) -> tuple:
    return (_speed(run, 1, 10.9, paper_y_cm_s), _speed(run, 0, 14.0, paper_x_cm_s))


NO_FEAE = "admittance without FEAE (pinv)"
_NO_FEAE_PAYLOAD = (
    Claim("adm_no_feae_pinv", NO_FEAE, "10 N payload: handle sinks", 0.69, r.sink_cm(-10.0),
          "within 10%", c.within(0.10), r.estimate_reason(-10.0), "cm"),
    Claim("adm_no_feae_pinv", NO_FEAE, "about 30 N saturates joint 2 (ticks)", None,
          r.saturated_ticks(1), "> 0 (the paper: saturated)", c.positive,
          "joint 2 did not saturate", "ticks"),
    Claim("adm_no_feae_pinv", NO_FEAE, "joint 2 torque at rest", 26.0, r.rest_torque_nm(1),
          "within 1 Nm", c.within_abs(1.0), "", "Nm"),
)  # fmt: skip


def _feae_payload(run: str) -> tuple[Claim, ...]:
    """Admittance with FEAE (sec. 4.3, Fig. 11): the 31 N payload."""
    label = "admittance with FEAE ({controller})"
    return (
        Claim(run, label, "31 N payload: handle sinks", 1.96, r.sink_cm(-31.0),
              "within 10% of 31 N / K_d = 2.07 cm", c.near(31.0 / 15.0, 0.1 * 31.0 / 15.0),
              "", "cm"),
        Claim(run, label, "torque-saturation ticks", 0, r.metric("torque_saturation_ticks"),
              "0", c.zero, "a joint saturated", "ticks"),
        Claim(run, label, "stiffness z", 1582.0, r.metric("stiffness_z_n_per_m"),
              "within 5% of 1500 N/m", c.near(1500.0, 75.0), r.estimate_reason(-31.0), "N/m"),
        Claim(run, label, "stiffness error", 5.47, r.metric("stiffness_z_error_pct"), "< 5%",
              c.below(5.0), "see the stiffness row", "%"),
        Claim(run, label, "joint 2 torque at rest", 8.5, r.rest_torque_nm(1), "within 1.5 Nm",
              c.within_abs(1.5),
              "our FEAE configuration differs from the paper's (its final pose is not given)",
              "Nm"),
    )  # fmt: skip


BEYOND = "beyond: 30 N from q0 ({controller})"
# the servo clips at tau_lim: a joint that saturates reads exactly 1
_BEYOND = (
    Claim("payload30_pinv", BEYOND, "torque-saturation ticks", None,
          r.metric("torque_saturation_ticks"), "> 0 (baseline saturates)", c.positive,
          "the baseline did not saturate", "ticks"),
    Claim("payload30_pinv", BEYOND, "max |tau| / tau_lim", None, r.metric("max_torque_ratio"),
          ">= 1 (the baseline reaches a limit)", c.at_least(1.0 - 1e-9),
          "the baseline stayed inside every limit", ""),
    Claim("payload30_hqp", BEYOND, "torque-saturation ticks", None,
          r.metric("torque_saturation_ticks"), "0 (every joint within its limit)", c.zero,
          "the QP let a joint saturate", "ticks"),
    Claim("payload30_hqp", BEYOND, "max |tau| / tau_lim", None, r.metric("max_torque_ratio"),
          "< 1 for the QP", c.below(1.0), "a joint reached its limit", ""),
)  # fmt: skip

CLAIMS: tuple[Claim, ...] = (
    *_feae("feae_pinv"),
    *_feae("feae_hqp"),
    *_force("force_ndob", "force estimation, NDOB, realism knobs on"),
    *_force("force_ndob_perfect", "force estimation, NDOB, perfect model"),
    *_force("force_momentum", "force estimation, momentum observer, knobs on"),
    *_speeds("adm_no_feae_pinv", 5.31, None),
    *_speeds("adm_feae_pinv", None, 5.57),
    *_speeds("adm_feae_hqp", None, 5.57),
    *_NO_FEAE_PAYLOAD,
    *_feae_payload("adm_feae_pinv"),
    *_feae_payload("adm_feae_hqp"),
    *_BEYOND,
)
