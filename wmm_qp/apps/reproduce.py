"""``wmm-qp reproduce``: every experiment of the paper, its recordings and figures, and
REPRODUCTION.md, a table of the paper's numbers against ours.

Nothing in the table is typed by hand: each row's value comes from a run made here, and
each verdict from a rule stated in the row. A row we do not reproduce says why.
"""

from __future__ import annotations

import dataclasses
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.paths import TASKS_DIR
from wmm_qp.runtime.run import RunResult, run_task
from wmm_qp.task import load_task

B_D_XY_N_S_M = 200.0  # the paper's B_d in x and y (sec. 4.3)


@dataclass(frozen=True)
class Experiment:
    """One run: a task file and the overrides that make it the paper's experiment."""

    key: str
    task_file: str
    what: str
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)


EXPERIMENTS = (
    Experiment(
        "feae_pinv",
        "feae_reconfiguration.toml",
        "FEAE, paper's projector",
        {"controller": {"kind": "pinv"}},
    ),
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
        "adm_feae_pinv",
        "admittance_feae.toml",
        "admittance with FEAE, eq. 2 + eq. 30",
        {"controller": {"kind": "pinv"}},
    ),
    Experiment("adm_feae_hqp", "admittance_feae.toml", "admittance with FEAE, hierarchical QP"),
    Experiment(
        "payload30_pinv",
        "payload_30n_from_q0.toml",
        "30 N from q0, eq. 2",
        {"controller": {"kind": "pinv"}},
    ),
    Experiment("payload30_hqp", "payload_30n_from_q0.toml", "30 N from q0, hierarchical QP"),
)


def _task_for(exp: Experiment):
    task = load_task(TASKS_DIR / exp.task_file)
    overrides = dict(exp.overrides)
    if overrides.get("realism") == "perfect":
        perfect = dataclasses.asdict(task.realism.perfect())
        overrides["realism"] = {
            k: list(v) if isinstance(v, tuple) else v for k, v in perfect.items()
        }
    return task.with_overrides(**overrides) if overrides else task


@dataclass
class Row:
    """A line of the table: the paper's value, ours, and whether ours reproduces it."""

    experiment: str
    quantity: str
    paper: float | None
    ours: float | None
    rule: str
    ok: bool | None
    why: str = ""
    unit: str = ""
    # the row's rule as code, check(ours, paper): kept so that a test can show it can fail
    check: Callable[[float, float | None], bool] | None = dataclasses.field(
        default=None, repr=False, compare=False
    )

    @property
    def diff(self) -> float | None:
        if self.paper is None or self.ours is None:
            return None
        return self.ours - self.paper


def _segment(result: RunResult, kind: str, axis: int, force: float) -> dict | None:
    for seg in result.metrics["segments"]:
        if seg["kind"] == kind and abs(seg["force_world_n"][axis] - force) < 1e-9:
            return seg
    return None


def _rest_torque_nm(result: RunResult, joint: int) -> float | None:
    """Mean |tau| of a joint before the first force acts (the arm at rest, Fig. 11)."""
    log = result.log
    forces = log.meta.get("forces", [])
    t_end = min((f["start_s"] for f in forces), default=log["t_s"][-1])
    mask = (log["t_s"] >= 1.0) & (log["t_s"] < t_end)
    if not mask.any():
        return None
    return float(np.mean(np.abs(log["tau_applied_nm"][mask, joint])))


def _estimate_reason(result: RunResult, seg: dict | None) -> str:
    """Why a payload's displacement is off: what the observer read during the hold, and
    whether the joints left their ranges (a limit stop's torque reads as external force)."""
    if seg is None:
        return "the segment is missing from the run"
    log = result.log
    t = log["t_s"]
    hold = (t >= seg["start_s"] + 0.5 * (seg["end_s"] - seg["start_s"])) & (t <= seg["end_s"] - 0.5)
    f_est = float(np.mean(log["f_est_world_n"][hold, 2])) if hold.any() else float("nan")
    text = (
        f"the observer read {f_est:.2f} N for the {seg['force_world_n'][2]:g} N payload, and "
        "the admittance sinks the handle by the estimate over K_d"
    )
    lo = np.array([-np.inf if v is None else v for v in log.meta["q_lower"]])
    hi = np.array([np.inf if v is None else v for v in log.meta["q_upper"]])
    q_seg = log["q"][t <= seg["end_s"]]
    jl = int(np.any((q_seg < lo) | (q_seg > hi), axis=1).sum())
    if jl:
        text += (
            f"; eq. 2 ignores joint limits and had joints past them for {jl} ticks by the "
            "segment's end (a limit stop's torque reads as an external force)"
        )
    q0, q_start = log["q"][0, 3:], log["q"][np.argmax(t >= seg["start_s"]), 3:]
    moved = float(np.max(np.abs(q_start - q0)))
    if moved > 0.02:
        text += (
            f"; the arm had moved {moved:.2f} rad from its start before the payload "
            "(eq. 2 shares the base's motion during the pushes with the arm), and the "
            "model error's bias changes with the configuration"
        )
    return text


def _within(rel: float) -> Callable[[float, float], bool]:
    return lambda ours, paper: abs(ours - paper) <= rel * abs(paper)


def build_rows(results: dict[str, RunResult]) -> list[Row]:
    """The table of the paper's numbers against ours, from the runs."""
    m = {k: r.metrics for k, r in results.items()}
    rows: list[Row] = []

    def add(exp, quantity, paper, ours, rule, check, why_not="", unit=""):
        ok = None if ours is None else bool(check(ours, paper))
        rows.append(Row(exp, quantity, paper, ours, rule, ok, "" if ok else why_not, unit, check))

    # ---- FEAE reconfiguration (sec. 4.2) ----------------------------------------------
    for key in ("feae_pinv", "feae_hqp"):
        mm = m[key]
        label = f"FEAE reconfiguration ({mm['controller']})"
        add(label, "H at start", 0.978e-2, mm["feae_h_start"], "within 1%", _within(0.01))
        add(
            label,
            "H at end",
            2.012e-2,
            mm["feae_h_end"],
            ">= 0.0200",
            lambda o, p: o >= 0.0200,
            "FEAE stopped short of H = 0.0200",
        )
        gain = 100.0 * (mm["feae_h_end"] / mm["feae_h_start"] - 1.0)
        add(
            label,
            "H increase",
            105.73,
            gain,
            "within 5 points",
            lambda o, p: abs(o - p) <= 5.0,
            "",
            "%",
        )
        ratio = mm["tau_w_norm_end"] / mm["tau_w_norm_start"]
        add(
            label,
            "gravity ||W_tau tau|| end / start",
            0.59 / 1.39,
            ratio,
            "within 0.05",
            lambda o, p: abs(o - p) <= 0.05,
        )
        add(
            label,
            "gravity ||W_tau tau|| at start",
            1.39,
            mm["tau_w_norm_start"],
            "within 10%",
            _within(0.10),
            f"not comparable in absolute terms: Table 1's W_tau on Kinova's published Gen3 "
            f"parameters gives {mm['tau_w_norm_start']:.2f} Nm at q0 (the paper's scaling of "
            "Fig. 6b is not stated); the ratio above is what FEAE changes",
            "Nm",
        )
        add(
            label,
            "end-effector drift",
            None,
            mm["ee_drift_max_m"],
            "< 1 mm",
            lambda o, p: o < 1e-3,
            "the end effector moved",
            "m",
        )
        add(
            label,
            "joint-limit violations",
            None,
            mm["joint_limit_violations"],
            "0",
            lambda o, p: o == 0,
            "a joint left its range",
            "ticks",
        )

    # ---- force estimation (Table 2) ----------------------------------------------------
    paper_max, paper_rms = (3.34, 3.02, 4.56), (1.14, 0.91, 1.02)
    for key in ("force_ndob", "force_ndob_perfect", "force_momentum"):
        mm = m[key]
        label = {
            "force_ndob": "force estimation, NDOB, realism knobs on",
            "force_ndob_perfect": "force estimation, NDOB, perfect model",
            "force_momentum": "force estimation, momentum observer, knobs on",
        }[key]
        for i, axis in enumerate("xyz"):
            add(
                label,
                f"max error {axis}",
                paper_max[i],
                mm["force_error_max_n"][i],
                "<= paper",
                lambda o, p: o <= p,
                "above the paper's error",
                "N",
            )
            add(
                label,
                f"RMS error {axis}",
                paper_rms[i],
                mm["force_error_rms_n"][i],
                "<= paper",
                lambda o, p: o <= p,
                "above the paper's error",
                "N",
            )

    # ---- horizontal guidance and payloads (sec. 4.3) -----------------------------------
    for key, paper_vy, paper_vx in (
        ("adm_no_feae_pinv", 5.31, None),
        ("adm_feae_pinv", None, 5.57),
        ("adm_feae_hqp", None, 5.57),
    ):
        res = results[key]
        label = f"admittance, {res.metrics['task']} ({res.metrics['controller']})"
        for axis, force, paper_v in ((1, 10.9, paper_vy), (0, 14.0, paper_vx)):
            seg = _segment(res, "user", axis, force)
            v = (
                None
                if seg is None or seg["steady_velocity_m_s"] is None
                else (100.0 * seg["steady_velocity_m_s"][axis])
            )
            target = 100.0 * force / B_D_XY_N_S_M
            name = f"{'xy'[axis]} speed under {force:g} N"
            if paper_v is None:
                add(
                    label,
                    name + " (F/B_d)",
                    target,
                    v,
                    "within 5% of F/B_d",
                    _within(0.05),
                    "the force estimate during the motion is off (friction of creeping joints)",
                    "cm/s",
                )
            else:
                add(
                    label,
                    name,
                    paper_v,
                    v,
                    "within 5% of the paper",
                    _within(0.05),
                    f"we follow B_d = {B_D_XY_N_S_M:g} N s/m (F/B_d = {target:.2f} cm/s); the "
                    f"paper's {paper_v} cm/s is {100 * (1 - paper_v / target):.0f}% below its own "
                    "F/B_d",
                    "cm/s",
                )

    res = results["adm_no_feae_pinv"]
    seg = _segment(res, "payload", 2, -10.0)
    dz = None if seg is None or seg["steady_dz_m"] is None else -100.0 * seg["steady_dz_m"]
    add(
        "admittance without FEAE (pinv)",
        "10 N payload: handle sinks",
        0.69,
        dz,
        "within 10%",
        _within(0.10),
        _estimate_reason(res, seg),
        "cm",
    )
    sat_j2 = int(np.sum(res.log["saturated"][:, 1] > 0.5))
    add(
        "admittance without FEAE (pinv)",
        "about 30 N saturates joint 2 (ticks)",
        None,
        sat_j2,
        "> 0 (the paper: saturated)",
        lambda o, p: o > 0,
        "joint 2 did not saturate",
        "ticks",
    )
    add(
        "admittance without FEAE (pinv)",
        "joint 2 torque at rest",
        26.0,
        _rest_torque_nm(res, 1),
        "within 1 Nm",
        lambda o, p: abs(o - p) <= 1.0,
        "",
        "Nm",
    )

    for key in ("adm_feae_pinv", "adm_feae_hqp"):
        res = results[key]
        mm = res.metrics
        label = f"admittance with FEAE ({mm['controller']})"
        seg = _segment(res, "payload", 2, -31.0)
        dz = None if seg is None or seg["steady_dz_m"] is None else -100.0 * seg["steady_dz_m"]
        add(
            label,
            "31 N payload: handle sinks",
            1.96,
            dz,
            "within 10% of 31 N / K_d = 2.07 cm",
            lambda o, p: abs(o - 31.0 / 15.0) <= 0.1 * 31.0 / 15.0,
            "",
            "cm",
        )
        add(
            label,
            "torque-saturation ticks",
            0,
            mm["torque_saturation_ticks"],
            "0",
            lambda o, p: o == 0,
            "a joint saturated",
            "ticks",
        )
        add(
            label,
            "stiffness z",
            1582.0,
            mm["stiffness_z_n_per_m"],
            "within 5% of 1500 N/m",
            lambda o, p: abs(o - 1500.0) <= 75.0,
            _estimate_reason(res, seg),
            "N/m",
        )
        add(
            label,
            "stiffness error",
            5.47,
            mm["stiffness_z_error_pct"],
            "< 5%",
            lambda o, p: o < 5.0,
            "see the stiffness row",
            "%",
        )
        add(
            label,
            "joint 2 torque at rest",
            8.5,
            _rest_torque_nm(res, 1),
            "within 1.5 Nm",
            lambda o, p: abs(o - p) <= 1.5,
            "our FEAE configuration differs from the paper's (its final pose is not given)",
            "Nm",
        )

    # ---- beyond the paper --------------------------------------------------------------
    for key in ("payload30_pinv", "payload30_hqp"):
        mm = m[key]
        label = f"beyond: 30 N from q0 ({mm['controller']})"
        expect_sat = mm["controller"] == "pinv"
        add(
            label,
            "torque-saturation ticks",
            None,
            mm["torque_saturation_ticks"],
            "> 0 (baseline saturates)" if expect_sat else "0 (every joint within its limit)",
            (lambda o, p: o > 0) if expect_sat else (lambda o, p: o == 0),
            "the baseline did not saturate" if expect_sat else "the QP let a joint saturate",
            "ticks",
        )
        # the servo clips at tau_lim: a joint that saturates reads exactly 1
        add(
            label,
            "max |tau| / tau_lim",
            None,
            mm["max_torque_ratio"],
            ">= 1 (the baseline reaches a limit)" if expect_sat else "< 1 for the QP",
            (lambda o, p: o >= 1.0 - 1e-9) if expect_sat else (lambda o, p: o < 1.0),
            "the baseline stayed inside every limit" if expect_sat else "a joint reached its limit",
            "",
        )
    return rows


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)) or float(v).is_integer() and abs(v) > 1:
        return f"{int(v)}"
    return f"{v:.4g}"


def render_markdown(
    rows: list[Row], results: dict[str, RunResult], out_dir: Path, elapsed_s: float
) -> str:
    lines = [
        "# Reproduction of the paper's numbers",
        "",
        "Generated by `wmm-qp reproduce` (do not edit by hand): every value in the *ours*",
        "column comes from a run made by that command; every verdict from the rule in its row.",
        f"Runs, recordings and figures: `{out_dir}` ({len(results)} runs, "
        f"{elapsed_s:.0f} s on {platform.machine()}, Python {platform.python_version()}).",
        "",
        "| experiment | quantity | paper | ours | ours - paper | unit | rule | reproduced |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = {True: "yes", False: "**no**", None: "n/a"}[r.ok]
        cells = (
            r.experiment,
            r.quantity,
            _fmt(r.paper),
            _fmt(r.ours),
            _fmt(r.diff),
            r.unit,
            r.rule,
            verdict,
        )
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    misses = [r for r in rows if r.ok is False]
    lines += ["", "## Not reproduced, and why", ""]
    if not misses:
        lines.append("Every row is reproduced.")
    for r in misses:
        why = r.why or "see the run's recording"
        lines.append(
            f"- {r.experiment}, {r.quantity}: ours {_fmt(r.ours)} {r.unit} against "
            f"{_fmt(r.paper)} ({r.rule}). {why}."
        )
    lines += [
        "",
        "## Runs",
        "",
        "| run | task | controller | solver | recording |",
        "|---|---|---|---|---|",
    ]
    for key, res in results.items():
        mm = res.metrics
        lines.append(
            f"| {key} | {mm['task']} | {mm['controller']} | {mm['solver'] or '-'} |"
            f" `{res.rrd_path}` |"
        )
    return "\n".join(lines) + "\n"


def reproduce(
    out_dir: str | Path = "logs/reproduce",
    report: str | Path = "REPRODUCTION.md",
    progress: Callable[[str, int, int], None] | None = None,
) -> tuple[list[Row], Path]:
    """Run every experiment, write recordings and figures under ``out_dir`` and the table."""
    from wmm_qp.records.plots import render_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[str, RunResult] = {}
    for exp in EXPERIMENTS:
        task = _task_for(exp)

        def tick(i: int, n: int, key: str = exp.key) -> None:
            if progress is not None:
                progress(key, i, n)

        res = run_task(task, rrd_path=out / f"{exp.key}.rrd", progress=tick)
        render_figures(res.log, out / exp.key)
        results[exp.key] = res
    rows = build_rows(results)
    text = render_markdown(rows, results, out, time.perf_counter() - t0)
    report = Path(report)
    report.write_text(text)
    return rows, report
