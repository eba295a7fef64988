"""mocap_client's rerun columns: every logged frame's cloud (finite points only) and head pose are
in the recording at the frame's stamp, as ``rr.log`` at that stamp would have put them."""

from __future__ import annotations

import numpy as np
import rerun as rr
from shared_attention.modules.mocap_client.rr_columns import FrameColumns, warm_up
from shared_attention.runtime.rerun_blueprint import TIMELINE


def _table(path):
    return rr.chunk.RrdReader(str(path)).stream().collect().reader(index=TIMELINE).to_arrow_table()


def test_columns_hold_each_frame_as_a_log_would(tmp_path):
    warm_up()
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, (1.0, 2.0, 3.0)
    logged = rr.RecordingStream("mocap_rr_columns_test", recording_id="a")
    logged.save(str(tmp_path / "log.rrd"))
    batched = rr.RecordingStream("mocap_rr_columns_test", recording_id="b")
    batched.save(str(tmp_path / "columns.rrd"))
    clouds = [np.arange(12.0).reshape(4, 3), np.array([[np.nan, 0.0, 0.0], [1.0, 1.0, 1.0]]), np.zeros((0, 3))]
    frames = FrameColumns(frames_per_send=3)
    full = []
    for k, cloud in enumerate(clouds):
        stamp_ns = 10**9 + k * 100_000_001
        logged.set_time(TIMELINE, timestamp=np.datetime64(stamp_ns, "ns"))
        logged.log("world/mocap/markers", rr.Points3D(cloud[np.all(np.isfinite(cloud), axis=1)], radii=0.006))
        logged.log("world/alice/head", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        full.append(frames.add(stamp_ns, cloud, {"alice": T}))
    assert full == [False, False, True]
    assert frames.send(batched) == 3 and len(frames) == 0 and frames.send(batched) == 0
    logged.flush()
    batched.flush()
    a, b = _table(tmp_path / "log.rrd"), _table(tmp_path / "columns.rrd")
    # as integers: pyarrow turns a nanosecond stamp that is no whole microsecond into datetime only with pandas
    assert a.column(TIMELINE).cast("int64").to_pylist() == b.column(TIMELINE).cast("int64").to_pylist()
    for col in (
        "/world/mocap/markers:Points3D:positions",
        "/world/alice/head:Transform3D:mat3x3",
        "/world/alice/head:Transform3D:translation",
    ):
        assert a.column(col).to_pylist() == b.column(col).to_pylist(), col
    assert b.column("/world/mocap/markers:Points3D:positions").to_pylist()[1] == [[1.0, 1.0, 1.0]]
