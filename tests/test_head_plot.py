"""head_ctrl's neck plot: one entity of seven series, gathered as rows and sent as one column."""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow as pa
import pytest
import rerun as rr
from shared_attention.modules.head_ctrl.component import RR_NECK_PATH, RR_NECK_SERIES
from shared_attention.runtime.recording import SegmentedRecording, merge_run


@pytest.mark.system
def test_the_neck_plot_goes_out_as_one_column_of_its_series(tmp_path: Path) -> None:
    rec = SegmentedRecording("head_ctrl", tmp_path, "rec-neck")
    t0 = 1_700_000_000_000_000_000
    n = len(RR_NECK_SERIES)
    rows = [tuple(math.nan if (i == 0 and k >= 2) else 0.1 * i + k for k in range(n)) for i in range(20)]
    for i, row in enumerate(rows):
        rec.scalars.add(RR_NECK_PATH, t0 + i * 100_000_000, row)
    assert rec.scalars.pending() == 20
    rec.close()
    assert rec.scalars.sent == 20
    (f,) = merge_run(tmp_path)
    t = rr.chunk.RrdReader(str(f)).stream().collect().reader(index="time").to_arrow_table()
    stamps = t.column("time").cast(pa.int64()).to_pylist()
    got = {s: v for s, v in zip(stamps, t.column(f"/{RR_NECK_PATH}:Scalars:scalars").to_pylist(), strict=True) if v}
    assert sorted(got) == [t0 + i * 100_000_000 for i in range(20)]
    assert got[t0 + 100_000_000] == pytest.approx(list(rows[1]))
    assert got[t0][:2] == pytest.approx([0.0, 1.0]) and all(math.isnan(x) for x in got[t0][2:])
