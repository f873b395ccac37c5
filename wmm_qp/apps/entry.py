"""The ``wmm-qp`` console script: :func:`wmm_qp.apps.cli.main`, with Ctrl-C or SIGTERM
during its imports (the first few tenths of a second) ending in one line and exit 130,
not a traceback. Light: it imports nothing before it has taken the signals."""

from __future__ import annotations

import signal
import sys


def _interrupt(signum, frame) -> None:  # noqa: ARG001
    raise KeyboardInterrupt


def main() -> int:
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        from wmm_qp.apps.cli import main as cli_main
    except KeyboardInterrupt:
        print("wmm-qp: interrupted", file=sys.stderr)
        return 130
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
