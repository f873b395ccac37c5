"""The repository's tools, beside the library: the latency benchmark (``wmm-qp bench``,
:mod:`wmm_qp_tools.bench`) and the reproduction of the paper's numbers
(``wmm-qp reproduce``, :mod:`wmm_qp_tools.reproduce`). Installed by the same pyproject;
nothing in :mod:`wmm_qp` imports them but the command line, when one of them is asked for."""
