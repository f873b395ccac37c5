"""An old commit's tree in a temporary folder, for the A/B scripts beside this file."""

import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def old_tree(rev: str, prefix: str) -> Path:
    """``git archive REV`` of this repository, extracted into a new temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder
