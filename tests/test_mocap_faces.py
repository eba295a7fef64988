"""mocap_client's ``faces`` port: a frame's head poses every 0.1 s of frame stamps, the same poses as
``head_pose`` with their own messages. No Zenoh: the shell's ``publish`` is a recorder."""

from __future__ import annotations

import time

import numpy as np
from shared_attention.modules.mocap_client.cap_model import from_person
from shared_attention.modules.mocap_client.component import MocapClient
from shared_attention.modules.mocap_client.sources.frame import SourceFrame
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.params import add_params
from shared_attention.runtime.run import common_parser
from shared_attention.scene.scenario import load_knowledge


def test_faces_go_out_every_tenth_of_a_second_with_the_frames_head_poses():
    parser = common_parser("mocap_client")
    add_params(parser, MocapClient.declaration.params)
    args = parser.parse_args(["--scenario", "face_to_face", "--rr-every", "0"])
    shell = MocapClient(args, None, load_knowledge("face_to_face"), Clock(time.time_ns()), None)
    shell.check_contract()
    shell.setup()
    sent: list[tuple[str, object]] = []
    shell.publish = lambda port, msg: sent.append((port, msg))
    person = shell.knowledge.persons[0]
    cap = from_person(person)
    T = person.T_world_head_nominal()
    p_world = cap.p_head_markers @ T[:3, :3].T + T[:3, 3]
    t0, frame_ns = 10**9, 8_333_333
    for i in range(120):  # one second at 120 Hz
        shell.process(SourceFrame(t0 + i * frame_ns, i, p_world[np.random.default_rng(i).permutation(cap.n)]))
    poses = [m for port, m in sent if port == "head_pose"]
    faces = [m for port, m in sent if port == "faces"]
    assert len(poses) == 120
    assert len(faces) == 10, [m.stamp_ns for m in faces]
    assert all(11 <= (b.stamp_ns - a.stamp_ns) / frame_ns <= 13 for a, b in zip(faces, faces[1:], strict=False))
    by_stamp = {m.stamp_ns: m for m in poses}
    for m in faces:
        twin = by_stamp[m.stamp_ns]
        assert m is not twin and m.gaze_origin_m == twin.gaze_origin_m and m.T_world_head == twin.T_world_head
