"""Component columns for rerun's ``send_columns``, built straight from numpy arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

from wmm_qp.records.rrd import rr
from wmm_qp.records.runlog import COLUMNS

SCALARS = "Scalars:scalars"


class ArrowBatch:
    """A ready arrow array, as rerun's ComponentBatchLike protocol wants it."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


class ColumnFactory:
    """Component columns straight from numpy arrays.

    rerun's archetype ``.columns()`` builders cost about 1 ms per call (validation and
    conversion in Python), which at 45 entities per batch would dominate a run. The
    descriptors and arrow types are taken once from those same builders, so what is sent
    is what they would send (a test checks this), at a fraction of the cost. The
    descriptors are the same for every recording: taken once per process.
    """

    _SPEC: dict[str, tuple[Any, pa.DataType]] | None = None

    def __init__(self) -> None:
        if ColumnFactory._SPEC is None:
            ColumnFactory._SPEC = self._spec()
        self.spec = ColumnFactory._SPEC

    @staticmethod
    def _spec() -> dict[str, tuple[Any, pa.DataType]]:
        z3, q4 = np.zeros((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]])
        templates = [
            rr.Scalars.columns(scalars=np.zeros(1)),
            rr.Transform3D.columns(translation=z3, quaternion=q4),
            rr.Arrows3D.columns(origins=z3, vectors=z3),
            rr.Ellipsoids3D.columns(centers=z3, half_sizes=z3 + 1.0, quaternions=q4),
            rr.Points3D.columns(positions=z3, labels=["label"]),
            rr.Points2D.columns(positions=z3[:, :2]),
            rr.Arrows2D.columns(origins=z3[:, :2], vectors=z3[:, :2]),
        ]
        spec: dict[str, tuple[Any, pa.DataType]] = {}
        for cols in templates:
            for c in cols:
                d = c.component_descriptor()
                spec[str(d)] = (d, c.component_batch.as_arrow_array().type)
        return spec

    def __call__(
        self, key: str, values: np.ndarray, per_row: int = 1, lengths: np.ndarray | None = None
    ) -> rr.ComponentColumn:
        """Column ``key`` (e.g. "Scalars:scalars") with ``per_row`` instances per row, or
        ``lengths[i]`` instances in row i (0: the row clears the entity)."""
        descriptor, arrow_type = self.spec[key]
        if pa.types.is_string(arrow_type):
            arr = pa.array([str(v) for v in np.asarray(values).reshape(-1)], type=arrow_type)
        elif pa.types.is_fixed_size_list(arrow_type):
            flat = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
            arr = pa.FixedSizeListArray.from_arrays(
                pa.array(flat, type=arrow_type.value_type), type=arrow_type
            )
        else:
            flat = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
            arr = pa.array(flat, type=arrow_type)
        if lengths is not None:
            offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int32)
        else:
            n_rows = len(arr) // per_row
            offsets = np.arange(0, n_rows * per_row + 1, per_row, dtype=np.int32)
        return rr.ComponentColumn(descriptor, ArrowBatch(arr), offsets=offsets)


def column_spec() -> dict[str, int]:
    """Every run-log column's width (the meta's ``columns``: what a reader expects)."""
    return {name: width for name, (width, _, _) in COLUMNS.items()}
