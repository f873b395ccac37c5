"""Experiment runners (the paper's sections) callable from the CLI and from Python."""

from wmm_qp.experiments.feae_reconfiguration import run_feae_reconfiguration

__all__ = ["run_feae_reconfiguration"]
