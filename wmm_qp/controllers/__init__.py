"""Redundancy resolution: the pseudoinverse baseline (eq. 2) and the QP controllers."""
