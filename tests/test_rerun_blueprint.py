"""The viewer's "attention vs truth" panel: names over time on a state timeline, not ids on a y axis."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import rerun as rr
from shared_attention.modules.geo import component as geo_component
from shared_attention.runtime.rerun_blueprint import (
    NO_ATTENTION,
    AttentionLanes,
    attention_path,
    attention_states,
    state_colour,
    write_blueprint_rrd,
)
from shared_attention.sim import component as sim_component


def blueprint_views(path) -> dict[str, str]:
    """space origin -> view class of the blueprint stored in ``path``."""
    reader = rr.chunk.RrdReader(str(path))
    views = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in rb.schema.names:
            origin = rb.column("ViewBlueprint:space_origin").to_pylist()[0][0]
            views[origin] = rb.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
    return views


def test_attention_vs_truth_is_a_state_timeline_per_person(tmp_path):
    views = blueprint_views(write_blueprint_rrd(tmp_path / "bp.rrd", "shared_attention", "t", ["alice", "bob"]))
    assert views["attention/alice"] == "StateTimeline"
    assert views["attention/bob"] == "StateTimeline"
    assert not any(o.startswith("attention/") and v == "TimeSeries" for o, v in views.items())


def test_lanes_log_the_attended_name_on_change_only(tmp_path):
    out = tmp_path / "lanes.rrd"
    stream = rr.RecordingStream("t", recording_id="lanes")
    stream.save(str(out))
    lanes = AttentionLanes()
    logged = []
    for k, name in enumerate(["cup", "cup", None, "cup", "toolbox", "toolbox"]):
        stream.set_time("time", timestamp=np.datetime64(k * 10**9, "ns"))
        logged.append(lanes.log(stream, "alice", "geo", name))
    stream.flush()
    stream.disconnect()
    assert logged == [True, False, True, True, True, False]
    table = rr.chunk.RrdReader(str(out)).stream().collect().reader(index="time").to_arrow_table()
    states = [v[0] for v in table.column("/attention/alice/geo:StateChange:state").to_pylist() if v]
    assert states == ["cup", NO_ATTENTION, "cup", "toolbox"]
    assert not any("Scalars" in c for c in table.column_names)


def test_states_share_colours_across_processes_and_name_none():
    cfg = attention_states(["toolbox", "cup", "cup"])
    values = cfg.values.as_arrow_array().to_pylist()
    assert values == [NO_ATTENTION, "cup", "toolbox"]
    assert state_colour("cup") == state_colour("cup") != state_colour("toolbox")


def test_unknown_source_is_refused():
    with pytest.raises(ValueError, match="attention source"):
        attention_path("alice", "viman")


@pytest.mark.parametrize("module", [sim_component, geo_component])
def test_components_log_no_attention_scalar(module):
    assert 'log_scalar(f"attention/' not in inspect.getsource(module)
