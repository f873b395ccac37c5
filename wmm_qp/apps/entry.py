"""The ``wmm-qp`` console script (and ``python -m wmm_qp``): :func:`wmm_qp.apps.cli.main`,
with Ctrl-C, SIGTERM or SIGHUP during its imports (the first few tenths of a second, longer
on a loaded machine) ending in one line and exit 130, not a traceback, and one after the
command's last line (while the interpreter cleans up) ending the process with the
command's own exit code. Light: it imports
nothing heavy before it has taken the signals, and it only records them while the
imports run (an interrupt raised inside a compiled module's import, numpy's, turns into
an ImportError with a page of advice)."""

from __future__ import annotations

import sys

from wmm_qp.signals import StopRequest


def main() -> int:
    with StopRequest().installed() as stop:
        from wmm_qp.apps.cli import main as cli_main
    if stop.signum is not None:
        print("wmm-qp: interrupted", file=sys.stderr)
        return 130
    return cli_main(process=True)


if __name__ == "__main__":
    sys.exit(main())
