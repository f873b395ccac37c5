"""The ``[support]`` table: when the support mode triggers and releases, and its spring
(:mod:`wmm_qp.control.support` runs it)."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.options import option


@dataclass(frozen=True)
class SupportConfig:
    """The ``[support]`` table."""

    enabled: bool = option(True, "hold the handle when the user stumbles (control/support.py)")
    trigger_down_n: float = option(
        40.0, "downward load that can trigger the mode", unit="N", positive=True
    )
    trigger_horizontal_n: float = option(
        20.0, "horizontal load that must come with it", unit="N", positive=True
    )
    trigger_rise_n: float = option(
        30.0, "rise of the downward load within rise_window_s (sudden)", unit="N", positive=True
    )
    rise_window_s: float = option(0.5, "window of that rise", unit="s", positive=True)
    rated_lean_n: float = option(
        40.0,
        "the rated lean: the heaviest downward load of normal use; its mean over sustained_s"
        " at or above this triggers the mode however slowly it came (0.8 of the arm's"
        " 50 N rated support load: the mode is on before the load passes what the arm"
        " carries)",
        unit="N",
        positive=True,
    )
    sustained_s: float = option(
        0.2,
        "how long the rated lean must be exceeded on average (a spike shorter than this"
        " is not a fall; the trigger comes sustained_s / 2 after a ramp crosses it)",
        unit="s",
        positive=True,
    )
    release_down_n: float = option(
        20.0, "downward load below which the stumble is over", unit="N", positive=True
    )
    release_hold_s: float = option(
        1.0, "how long it must stay below before the mode releases", unit="s", positive=True
    )
    stiffness_n_m: float = option(
        3000.0, "horizontal stiffness about the anchor while on", unit="N/m", positive=True
    )
    damping_ratio: float = option(1.0, "damping ratio of that spring", positive=True)

    def validate(self) -> None:
        """Cross-field rules (from_table calls it): the release load lies below both
        trigger loads (else the mode would release while it triggers)."""
        for key in ("trigger_down_n", "rated_lean_n"):
            if self.release_down_n >= getattr(self, key):
                raise ValueError(
                    f"release_down_n: must be below {key} ({getattr(self, key):g} N),"
                    f" got {self.release_down_n:g}"
                )
