"""A seeded fuzz of the command line's inputs: a few hundred mutated copies of the shipped
task files (keys deleted, wrong types, NaN, inf, huge and nested values, unknown keys,
tables twice, garbage bytes, impossible scenes) and hostile ``--set`` items, each checked
(``run --check``) and one valid case in four run for 0.1 s. Every case ends in one
``error:`` line naming the file or the ``--set`` item with exit 2, or in a clean run;
never a traceback, another exit code, or a hang (tests/hostile_inputs.py)."""

from __future__ import annotations

from collections import Counter

from hostile_inputs import generate, run_all

SEED, FILES, SETS = 0, 220, 130


def test_no_generated_input_ends_in_a_traceback_a_hang_or_an_unnamed_error(tmp_path):
    outcomes = run_all(generate(SEED, FILES, SETS), tmp_path)
    failed = [f"{o.case.name}: {o.problem} (exit {o.rc}): {o.err[-200:]}" for o in outcomes
              if o.problem]  # fmt: skip
    assert not failed, "\n".join(failed)
    codes = Counter(o.rc for o in outcomes)
    # the cases are hostile, not only broken: many are refused, some are valid and run
    assert codes[2] > len(outcomes) // 2 and codes[0] > 20
    assert sum(o.case.run and o.rc == 0 for o in outcomes) >= 5
