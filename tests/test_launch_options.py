"""``launch --ros2 [--ros-domain N]``, ``--viewer`` / ``--web`` and ``--record``: what they start."""

from __future__ import annotations

import argparse

import pytest
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.runtime.session import add_launch_arguments, component_args, launched_components


def parse(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_launch_arguments(p)
    return p.parse_args(list(argv))


def test_ros2_is_off_by_default_and_added_by_the_flag():
    names, extra = launched_components(parse("face_to_face"))
    assert names.split(",") == list(LAUNCH_ORDER) and extra == {}
    names, extra = launched_components(parse("face_to_face", "--ros2", "--ros-domain", "7"))
    assert names.split(",") == [*LAUNCH_ORDER, "ros2"] and extra == {"ros2": ["--ros-domain", "7"]}
    names, _ = launched_components(parse("--ros2", "--components", "sim,mocap_client,ros2"))
    assert names == "sim,mocap_client,ros2"  # not twice


def test_viewer_flags():
    assert parse().viewer is None
    assert parse("--viewer").viewer == "native" and parse("--web").viewer == "web"
    with pytest.raises(SystemExit):
        parse("--viewer", "--web")


def test_record_keeps_inputs_and_every_components_outputs():
    extra = component_args(argparse.Namespace(record=True))
    assert "--record-inputs" in extra["sim"] and "--record-ports" not in extra["sim"]
    assert all("--record-ports" in extra[c] for c in LAUNCH_ORDER[1:])
    assert all("--record-ports" not in v for v in component_args(argparse.Namespace(record=False)).values())
