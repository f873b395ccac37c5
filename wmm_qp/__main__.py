"""``python -m wmm_qp``: the ``wmm-qp`` command line (:mod:`wmm_qp.apps.entry`)."""

import sys

from wmm_qp.apps.entry import main

sys.exit(main())
