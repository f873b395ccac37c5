"""``wmm-qp reproduce``: every experiment of the paper, its recordings and figures, and
REPRODUCTION.md, a table of the paper's numbers against ours.

Nothing in the table is typed by hand: each row's value comes from a run made here, and
each verdict from a rule stated in the row (:data:`wmm_qp_tools.reproduce.claims.CLAIMS`:
the paper's claim, the run it reads, the check). A row we do not reproduce says why.
"""
