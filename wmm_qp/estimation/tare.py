"""The tare of the force estimate: the observer's bias at rest, taken once the arm is still."""

from __future__ import annotations

import numpy as np

# The stillness test runs on blocks of this length (s): each arm joint's speed is the
# least-squares slope of its measured position over a block. With 1e-4 rad of encoder
# noise a 0.25 s block at 100 Hz fits a slope to about 3e-4 rad/s (1 sigma).
BLOCK_S = 0.25
# A block whose mean tau_d differs from the run's by more than this on any joint (Nm)
# starts the run again: a hand that arrives during the tare (about 0.3 Nm per newton on
# the shoulder and elbow joints). Block means at rest stay within 0.1 Nm of each other.
STEADY_NM = 0.3


class Tare:
    """The mean tau_d (7, Nm) over the first ``window_s = tare_s / 2`` seconds in which the
    arm is still, after the first ``tare_s / 2`` (the observer converging from 0).

    Why still: the observer's friction model cannot follow a joint creeping at a few
    mrad/s (the Coulomb term's tanh is then near zero while the true friction is about
    f_s), and a joint that stops keeps whatever static friction it stopped with. A tare
    taken while FEAE still reconfigures at the start (0.005 rad/s for about a second)
    therefore subtracts a friction torque that is gone once the arm stands: 0.4 N in y
    with hqp, 1.1 N in x with pinv for the whole run. The arm is still over a block when
    every joint's fitted speed |s_j| = |sum (t - t_bar)(q_j - q_bar)| / sum (t - t_bar)^2
    is below ``still_rad_s``; the tare is the mean over consecutive still blocks, and a
    moving block starts the count again, as does a block whose mean tau_d left the run's
    by ``STEADY_NM`` (a hand arriving). Until it is taken the offset is zero. A hand that
    rests steadily on the handle throughout is indistinguishable from a bias: nobody may
    touch the handle until the tare is taken; a steady hand heavier than the model's bias
    can be, though, is refused by the observer (``tare_max_n``: it resets the tare,
    which then counts again). A tare not taken by ``2 tare_s`` is not taken at all (the
    offset stays zero): a load that came later must not be tared out.
    """

    def __init__(self, tare_s: float, still_rad_s: float) -> None:
        if not (np.isfinite(tare_s) and tare_s >= 0 and still_rad_s > 0):
            raise ValueError(
                f"tare: tare_s must be >= 0 and still_rad_s > 0, got {tare_s!r}, {still_rad_s!r}"
            )
        self.settle_s = 0.5 * float(tare_s)
        self.window_s = 0.5 * float(tare_s)
        self.still_rad_s = float(still_rad_s)
        self.offset_nm = np.zeros(7)
        self.taken = False
        self.taken_at_s: float | None = None  # elapsed time at which it was taken
        self._block: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._run_sum = np.zeros(7)
        self._run_n = 0
        self._run_s = 0.0

    def reset(self) -> None:
        self.offset_nm[:] = 0.0
        self.taken = False
        self.taken_at_s = None
        self._block.clear()
        self._run_sum[:] = 0.0
        self._run_n = 0
        self._run_s = 0.0

    def add(self, elapsed_s: float, q_m: np.ndarray, tau_d: np.ndarray) -> None:
        """One tick's measured arm position (7, rad) and tau_d (7, Nm), ``elapsed_s`` after
        the first reading."""
        if self.taken or elapsed_s < self.settle_s or elapsed_s > 4.0 * self.settle_s:
            return
        self._block.append((elapsed_s, q_m.copy(), tau_d.copy()))
        t0 = self._block[0][0]
        if elapsed_s - t0 < BLOCK_S or len(self._block) < 3:
            return
        t = np.array([b[0] for b in self._block])
        q = np.array([b[1] for b in self._block])
        tau = np.array([b[2] for b in self._block])
        self._block.clear()
        dt = t - t.mean()
        speed = np.abs(dt @ (q - q.mean(axis=0))) / (dt @ dt)
        if speed.max() >= self.still_rad_s:  # moving: count again from the next block
            self._run_sum[:] = 0.0
            self._run_n = 0
            self._run_s = 0.0
            return
        if self._run_n and np.abs(tau.mean(axis=0) - self._run_sum / self._run_n).max() > (
            STEADY_NM
        ):  # the load changed: this block starts a new run
            self._run_sum[:] = 0.0
            self._run_n = 0
            self._run_s = 0.0
        self._run_sum += tau.sum(axis=0)
        self._run_n += len(t)
        self._run_s += t[-1] - t0
        if self._run_s >= self.window_s - 1e-9:
            self.offset_nm[:] = self._run_sum / self._run_n
            self.taken = True
            self.taken_at_s = float(elapsed_s)
