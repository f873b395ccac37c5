"""The ``wmm-qp`` console script: :func:`wmm_qp.apps.cli.main`, with Ctrl-C during its
imports (the first few tenths of a second) ending in one line and exit 130, not a
traceback."""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from wmm_qp.apps.cli import main as cli_main
    except KeyboardInterrupt:
        print("wmm-qp: interrupted", file=sys.stderr)
        return 130
    return cli_main()


if __name__ == "__main__":
    sys.exit(main())
