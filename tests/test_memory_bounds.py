"""Memory: a run whose log cannot fit is refused before it starts, saying how much it
needs; `inspect` checks a recording's declared column widths and meta before allocating
from them. Child processes run under an address-space limit, so that a failure here can
never take the machine's memory."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from wmm_qp.records.runlog import COLUMNS

TASK = Path(__file__).resolve().parent.parent / "tasks" / "admittance_feae.toml"
LIMIT_BYTES = 4 * 2**30


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def _cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wmm_qp.apps.cli", *argv], capture_output=True,
                          text=True, timeout=300, preexec_fn=_limited)  # fmt: skip


@pytest.mark.parametrize(("duration", "control_dt"), [("86400", "0.001"), ("40000", "0.01")])
def test_a_run_too_long_for_memory_is_refused_up_front_with_its_size(
    tmp_path, duration, control_dt
):
    task = tmp_path / "long.toml"
    task.write_text(f'name = "long"\nduration_s = {duration}\ncontrol_dt_s = {control_dt}\n')
    out = _cli("run", str(task), "--no-rrd", "--quiet", "--json")
    err = out.stderr.strip()
    assert out.returncode == 2 and "\n" not in err, err
    assert "memory" in err and "B per tick" in err and "available" in err
    assert out.stdout == ""


def _hostile_recording(path: Path, columns: dict, meta: dict) -> Path:
    """A small .rrd with a wmm_qp /run/meta of our choosing and three ticks of data."""
    rec = rr.RecordingStream("wmm_qp", recording_id="hostile")
    rec.save(str(path))
    doc = {"format": "wmm_qp.run/1", "meta": meta, "robot": {}, "columns": columns}
    rec.log("/run/meta", rr.TextDocument(json.dumps(doc)), static=True)
    ticks = np.arange(3)
    for name, (width, _, _) in COLUMNS.items():
        rec.send_columns(
            f"/runlog/{name}",
            indexes=[rr.TimeColumn("tick", sequence=ticks)],
            columns=rr.Scalars.columns(scalars=np.zeros(3 * width)).partition([width] * 3),
        )
    rec.flush()
    rec.disconnect()
    return path


GOOD_META = {"task": "t", "control_dt_s": 0.01, "tau_lim_nm": [40.0] * 7, "w_tau": [1.0] * 7,
             "q_lower": [None] * 10, "q_upper": [None] * 10, "forces": []}  # fmt: skip
WIDTHS = {name: width for name, (width, _, _) in COLUMNS.items()}
HOSTILE = {
    "a huge column width": (WIDTHS | {"t_s": 10**12}, GOOD_META, "t_s"),
    "a limit that is no list": (WIDTHS, GOOD_META | {"tau_lim_nm": "40"}, "tau_lim_nm"),
    "a time step that is negative": (WIDTHS, GOOD_META | {"control_dt_s": -1}, "control_dt_s"),
    "no joint limits": (WIDTHS, {k: v for k, v in GOOD_META.items() if k != "q_lower"},
                        "q_lower"),
}  # fmt: skip


@pytest.mark.parametrize("case", HOSTILE, ids=list(HOSTILE))
def test_inspect_refuses_a_recording_whose_meta_is_wrong_before_allocating(tmp_path, case):
    columns, meta, named = HOSTILE[case]
    rrd = _hostile_recording(tmp_path / "hostile.rrd", columns, meta)
    assert rrd.stat().st_size < 100_000
    out = _cli("inspect", str(rrd), "--json")
    err = out.stderr.strip()
    assert out.returncode == 2 and "\n" not in err, err
    assert named in err and str(rrd) in err


def test_a_good_small_recording_of_the_same_kind_reads(tmp_path):
    rrd = _hostile_recording(tmp_path / "fine.rrd", WIDTHS, GOOD_META)
    out = _cli("inspect", str(rrd), "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["duration_s"] == pytest.approx(0.03)
