"""mocap_client's shell: a frame's head poses go out before its rerun logging (the marker cloud and
each person's pose are off the marker-to-head-target path). No Zenoh: the shell's ``publish`` and
its recording stream are replaced by recorders of the order of calls."""

from __future__ import annotations

import time

import numpy as np
from shared_attention.modules.mocap_client.cap_model import from_person
from shared_attention.modules.mocap_client.component import MocapClient
from shared_attention.modules.mocap_client.rr_columns import FrameColumns
from shared_attention.modules.mocap_client.sources.frame import SourceFrame
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.params import add_params
from shared_attention.runtime.run import common_parser
from shared_attention.scene.scenario import load_knowledge


class _Stream:
    """A rerun recording stream that only notes what was logged, in ``calls``."""

    def __init__(self, calls: list[tuple[str, str]]) -> None:
        self.calls = calls

    def log(self, path: str, *_, **__) -> None:
        self.calls.append(("log", path))

    def send_columns(self, path: str, *_, **__) -> None:
        self.calls.append(("log", path))

    def set_time(self, *_, **__) -> None:
        pass


def _shell(calls: list[tuple[str, str]], rr_every: int) -> MocapClient:
    parser = common_parser("mocap_client")
    add_params(parser, MocapClient.declaration.params)
    MocapClient.add_arguments(parser)
    args = parser.parse_args(["--scenario", "face_to_face", "--rr-every", str(rr_every)])
    shell = MocapClient(args, None, load_knowledge("face_to_face"), Clock(time.time_ns()), _Stream(calls))
    shell.check_contract()  # the parameters' defaults filled in, as at a start
    shell.setup()
    shell._rr_frames = FrameColumns(frames_per_send=1)  # each logged frame sent at once
    shell.publish = lambda port, msg: calls.append(("publish", port))
    shell.log_scalar = lambda path, value: calls.append(("log", path))
    return shell


def test_a_logged_frame_logs_after_its_head_poses_are_out():
    calls: list[tuple[str, str]] = []
    every = 3
    shell = _shell(calls, every)
    person = shell.knowledge.persons[0]
    cap = from_person(person)
    T = person.T_world_head_nominal()
    p_world = cap.p_head_markers @ T[:3, :3].T + T[:3, 3]
    logged = 0
    for i in range(2 * every):
        calls.clear()
        shell.process(SourceFrame(10**9 + i * 8_333_333, i, p_world[np.random.default_rng(i).permutation(cap.n)]))
        ports = [x for kind, x in calls if kind == "publish"]
        assert "head_pose" in ports, f"frame {i}: no head pose"
        first_log = next((k for k, (kind, _) in enumerate(calls) if kind == "log"), None)
        if first_log is not None:
            logged += 1
            last_pose = max(k for k, c in enumerate(calls) if c == ("publish", "head_pose"))
            assert last_pose < first_log, f"frame {i}: logged before its head pose went out: {calls}"
            assert ("log", "world/mocap/markers") in calls and ("log", f"world/{person.name}/head") in calls
    assert logged == 2  # every 3rd of 6 frames


def test_logged_frames_wait_for_a_send_and_teardown_sends_the_rest():
    calls: list[tuple[str, str]] = []
    shell = _shell(calls, 1)
    shell._rr_frames = FrameColumns(frames_per_send=4)
    person = shell.knowledge.persons[0]
    cap = from_person(person)
    T = person.T_world_head_nominal()
    p_world = cap.p_head_markers @ T[:3, :3].T + T[:3, 3]
    sends = []
    for i in range(6):
        calls.clear()
        shell.process(SourceFrame(10**9 + i * 8_333_333, i, p_world))
        sends.append(("log", "world/mocap/markers") in calls)
    assert sends == [False, False, False, True, False, False]
    calls.clear()
    shell.teardown()
    assert ("log", "world/mocap/markers") in calls and ("log", f"world/{person.name}/head") in calls
