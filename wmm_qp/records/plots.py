"""PNG figures of a run, drawn from a :class:`RunLog` (live or read back from a recording).

Each figure corresponds to one of the paper's (Xing et al.):

- ``fig6_feae.png``: (a) the FEAE objective H (eq. 29) over the run; (b) the weighted
  joint torque norm ||W_tau tau|| (Nm, the applied torques) against the end effector's z
  displacement (cm), as the paper's Fig. 6b (the gravity torque of FEAE's model where no
  torques were logged).
- ``fig7_force_estimation.png``: estimated vs true handle force, x / y / z stacked (N)
  (paper Fig. 7).
- ``fig9_force_displacement.png`` (FEAE off) or ``fig10_force_displacement.png`` (FEAE
  on): the estimated handle force (N; the true one where no observer ran) and the
  end-effector displacement from its start (cm), per axis (paper Fig. 9 / 10).
- ``fig11_joint_torques.png``: the seven joint torques (Nm) against their limits (dashed),
  one column per run: this one, and a second (``inspect --against``) beside it, as the
  paper compares the configurations without and with FEAE (Fig. 11a / 11b).

A figure whose data is absent (all NaN, e.g. no observer ran) is skipped, with the reason,
in :attr:`FigureResult.skipped`. Matplotlib runs on the Agg backend (no display needed).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from wmm_qp.records.runlog import RunLog  # noqa: E402

log = logging.getLogger(__name__)

_AXES = ("x", "y", "z")
_EST_COLOR = "#f08c14"
_TRUE_COLOR = "#222222"
_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f5fd6")
_DPI = 130


@dataclass
class FigureResult:
    """What :func:`render_figures` did: files written, and figures skipped with the reason."""

    written: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def _has(x: np.ndarray) -> bool:
    return x.size > 0 and bool(np.any(np.isfinite(x)))


def _run_name(runlog: RunLog) -> str:
    """The run's task / controller / solver."""
    meta = runlog.meta
    return " / ".join(str(meta[k]) for k in ("task", "controller", "solver") if meta.get(k))


def _title(runlog: RunLog, what: str, *, two_lines: bool = False) -> str:
    """A title with the run's name after it (on its own line where ``two_lines``: a
    narrow panel would cut it)."""
    name = _run_name(runlog)
    if not name:
        return what
    return f"{what}\n[{name}]" if two_lines else f"{what}  [{name}]"


def _feae_enabled(runlog: RunLog) -> bool | None:
    meta = runlog.meta
    if isinstance(meta.get("feae"), dict) and "enabled" in meta["feae"]:
        return bool(meta["feae"]["enabled"])
    if "feae_enabled" in meta:
        return bool(meta["feae_enabled"])
    return None


def _min_span(ax: plt.Axes, values: np.ndarray, span: float, axis: str = "y") -> None:
    """Keep at least ``span`` (data units) of range on ``axis``, so round-off noise is not
    blown up."""
    v = values[np.isfinite(values)]
    if v.size and float(v.max() - v.min()) < span:
        mid = 0.5 * float(v.max() + v.min())
        (ax.set_ylim if axis == "y" else ax.set_xlim)(mid - 0.5 * span, mid + 0.5 * span)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _fig6(runlog: RunLog, path: Path) -> Path | str:
    t, h = runlog["t_s"], runlog["feae_h"]
    if not (_has(h) or _has(runlog["tau_w_norm"])):
        return "no FEAE objective H nor weighted torque norm in the log"
    fig, (ax_h, ax_w) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    ax_h.plot(t, h, color="#1f77b4", lw=1.6)
    ax_h.set_ylabel("H (-)")
    ax_h.set_xlabel("time (s)")
    # the run's name once, above both panels: beside (a)'s title it ran into (b)'s
    fig.suptitle(_run_name(runlog) or "FEAE")
    ax_h.set_title("(a) FEAE objective H (eq. 29)")
    # (b) as the paper: the weighted joint torque norm against the z displacement
    dz_cm, norm, what = _weighted_torque_vs_dz(runlog)
    sc = ax_w.scatter(dz_cm, norm, c=t, s=4, cmap="viridis")
    fig.colorbar(sc, ax=ax_w, label="time (s)")
    ax_w.set_xlabel(r"end-effector z displacement from start (cm)")
    _min_span(ax_w, dz_cm, 0.5, axis="x")  # a handle that holds its height: 0.5 cm wide
    ax_w.set_ylabel(r"$\|W_\tau\, \tau\|_2$ (Nm)")
    ax_w.set_title(f"(b) weighted joint torque norm vs z displacement\n(torques: {what})")
    for ax in (ax_h, ax_w):
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _weighted_torque_vs_dz(runlog: RunLog) -> tuple[np.ndarray, np.ndarray, str]:
    """(dz in cm, ||W_tau tau||, what tau is): the applied torques where the log has them
    (the load the arm carries), else the gravity-related torque of FEAE's model."""
    x = runlog["x_ee_m"]
    first = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    dz_cm = (x[:, 2] - (x[first[0], 2] if first.size else np.nan)) * 100.0
    tau, w = runlog["tau_applied_nm"], runlog.meta.get("w_tau")
    if _has(tau) and w is not None and len(w) == tau.shape[1]:
        return dz_cm, np.linalg.norm(tau * np.asarray(w, dtype=float), axis=1), "applied"
    return dz_cm, runlog["tau_w_norm"], "gravity, FEAE's model"


def _fig7(runlog: RunLog, path: Path) -> Path | str:
    t, est, true = runlog["t_s"], runlog["f_est_world_n"], runlog["f_true_world_n"]
    if not _has(est):
        return "no force estimate in the log (no observer ran)"
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7.5), constrained_layout=True)
    for i, (ax, a) in enumerate(zip(axes, _AXES, strict=True)):
        # the estimate underneath, the (smooth) truth on top so both stay visible
        ax.plot(t, est[:, i], color=_EST_COLOR, lw=1.1, alpha=0.9, label="estimated")
        ax.plot(t, true[:, i], color=_TRUE_COLOR, lw=1.8, label="true (simulated)", zorder=3)
        ax.set_ylabel(f"$F_{a}$ (N)")
        ax.grid(alpha=0.3)
        _min_span(ax, np.concatenate([true[:, i], est[:, i]]), 2.0)
    axes[0].legend(loc="upper right", fontsize=9)
    axes[0].set_title(_title(runlog, "handle force: estimated vs true"))
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def _fig9_10(runlog: RunLog, path: Path) -> Path | str:
    t, f, x = runlog["t_s"], runlog["f_est_world_n"], runlog["x_ee_m"]
    what = "estimated"
    if not _has(f):  # no observer ran: the true force is all there is
        f, what = runlog["f_true_world_n"], "true (simulated)"
    if not (_has(f) and _has(x)):
        return "no force or end-effector position in the log"
    first = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    if first.size == 0:
        return "no finite end-effector position in the log"
    disp_cm = (x - x[first[0]]) * 100.0
    fig, axes = plt.subplots(3, 2, sharex=True, figsize=(11, 7.5), constrained_layout=True)
    for i, a in enumerate(_AXES):
        ax_f, ax_x = axes[i]
        ax_f.plot(t, f[:, i], color=_AXIS_COLORS[i], lw=1.2)
        ax_f.set_ylabel(f"$F_{a}$ (N)")
        ax_x.plot(t, disp_cm[:, i], color=_AXIS_COLORS[i], lw=1.4)
        ax_x.set_ylabel(rf"$\Delta {a}_{{ee}}$ (cm)")
        _min_span(ax_f, f[:, i], 2.0)
        _min_span(ax_x, disp_cm[:, i], 0.2)
        for ax in (ax_f, ax_x):
            ax.grid(alpha=0.3)
    feae = _feae_enabled(runlog)
    mode = {True: "with FEAE", False: "without FEAE", None: ""}[feae]
    axes[0, 0].set_title(_title(runlog, f"{what} handle force {mode}".strip()))
    axes[0, 1].set_title("end-effector displacement from start")
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    return _save(fig, path)


def _torques(runlog: RunLog) -> tuple[np.ndarray, str]:
    tau = runlog["tau_applied_nm"]
    return (tau, "applied") if _has(tau) else (runlog["tau_m_nm"], "measured")


def _fig11(runlog: RunLog, path: Path, against: RunLog | None = None) -> Path | str:
    """The joint torques against their limits, one column per run: (a) this run, (b) the
    ``against`` run (the paper compares the configurations without and with FEAE)."""
    runs = [runlog] if against is None else [runlog, against]
    if not all(_has(_torques(r)[0]) for r in runs):
        return "no joint torques in the log"
    n = _torques(runlog)[0].shape[1]
    fig, axes = plt.subplots(n, len(runs), sharex="col", figsize=(5.5 * len(runs), 10),
                             constrained_layout=True, squeeze=False)  # fmt: skip
    for c, run in enumerate(runs):
        t, (tau, label) = run["t_s"], _torques(run)
        lim = run.meta.get("tau_lim_nm")
        lim = np.asarray(lim, dtype=float) if lim is not None else None
        for j in range(n):
            ax = axes[j, c]
            ax.plot(t, tau[:, j], color="#1f77b4", lw=1.2)
            if lim is not None and lim.size == n:
                for sgn in (1.0, -1.0):
                    ax.axhline(sgn * lim[j], color="#d62728", ls="--", lw=1.0)
                ax.set_ylim(-1.15 * lim[j], 1.15 * lim[j])
            ax.set_ylabel(rf"$\tau_{j + 1}$ (Nm)")
            ax.grid(alpha=0.3)
        feae = {True: "with FEAE", False: "without FEAE", None: ""}[_feae_enabled(run)]
        head = f"({'ab'[c]}) {label} joint torques {feae}; dashed: limits".replace("  ", " ")
        axes[0, c].set_title(_title(run, head, two_lines=True), fontsize=9)
        axes[-1, c].set_xlabel("time (s)")
    return _save(fig, path)


def render_figures(
    runlog: RunLog, out_dir: str | Path, against: RunLog | None = None
) -> FigureResult:
    """Draw every figure the log has data for into ``out_dir`` (created if needed);
    ``against``: a second run that Fig. 11 shows beside this one (paper Fig. 11a / 11b)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    feae = _feae_enabled(runlog)
    fd_name = {True: "fig10", False: "fig9", None: "fig9_10"}[feae] + "_force_displacement.png"
    jobs = (
        ("fig6_feae.png", _fig6),
        ("fig7_force_estimation.png", _fig7),
        (fd_name, _fig9_10),
        ("fig11_joint_torques.png", lambda log, path: _fig11(log, path, against)),
    )
    result = FigureResult()
    for name, draw in jobs:
        if runlog.n == 0:
            result.skipped[name] = "empty run log"
            continue
        got = draw(runlog, out / name)
        if isinstance(got, Path):
            result.written.append(got)
        else:
            result.skipped[name] = got
            log.info("skipped %s: %s", name, got)
    return result
