"""eval's source of persons without a launch: the components each run starts, and the head poses
the monitor records, for every ``--persons-from`` that launch accepts."""

from __future__ import annotations

import argparse

import pytest
from shared_attention.evaluation.monitor import head_pose_sources
from shared_attention.evaluation.run import eval_components, main
from shared_attention.runtime.registry import LAUNCH_ORDER
from shared_attention.runtime.session import PERSON_SOURCES


def _args(persons_from: str, robot: str = "sim") -> argparse.Namespace:
    return argparse.Namespace(
        persons_from=persons_from,
        robot=robot,
        ros_domain=None,
        ros_joints=None,
        ros_cameras=None,
        ros_controller=None,
        ros_compressed=False,
    )


def test_mocap_runs_the_default_components():
    components, extra = eval_components(_args("mocap"))
    assert components == ",".join(LAUNCH_ORDER) and extra == {}


def test_camera_puts_face_tracker_in_mocap_clients_place():
    components, extra = eval_components(_args("camera"))
    names = components.split(",")
    assert "face_tracker" in names and "mocap_client" not in names
    assert names.index("face_tracker") == LAUNCH_ORDER.index("mocap_client")
    assert extra["sim"] == ["--faces"]


def test_every_source_launch_accepts_gives_a_head_pose_publisher():
    for source in PERSON_SOURCES:
        try:
            names = eval_components(_args(source))[0].split(",")
        except ValueError:  # a source of a ROS 2 robot
            names = eval_components(_args(source, robot="ros2"))[0].split(",")
        assert len(head_pose_sources(names)) == 1, source


def test_head_pose_sources_are_the_head_pose_publishers():
    assert head_pose_sources(["sim", "mocap_client", "viman", "geo"]) == ("mocap_client",)
    assert head_pose_sources(["face_tracker", "geo", "head_ctrl"]) == ("face_tracker",)
    assert head_pose_sources(["geo", "no_such_component"]) == ()


def test_an_unknown_source_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        main(["face_to_face", "--persons-from", "webcam"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--persons-from" in err[0]


def test_a_source_refused_by_launch_is_refused_by_eval_in_one_line(capsys):
    if "ros4hri" not in PERSON_SOURCES:
        pytest.skip("no source that needs --robot ros2")
    assert main(["face_to_face", "--persons-from", "ros4hri"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--robot ros2" in err[0]


def test_two_hosts_take_the_persons_from_mocap(capsys):
    with pytest.raises(SystemExit) as e:
        main(["face_to_face", "--hosts", "2", "--persons-from", "camera"])
    assert e.value.code == 2 and "--persons-from camera" in capsys.readouterr().err
