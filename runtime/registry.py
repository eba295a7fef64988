"""Which class implements each component. Modules never import each other: only this table
(and the launcher through it) knows them all."""

from __future__ import annotations

import importlib

COMPONENTS: dict[str, str] = {
    "sim": "shared_attention.sim.component:Simulator",
    "mocap_client": "shared_attention.modules.mocap_client.component:MocapClient",
    "viman": "shared_attention.modules.viman.component:ViMan",
    "face_tracker": "shared_attention.modules.face_tracker.component:FaceTrackerShell",  # launch --persons-from camera
    "ros4hri_persons": "shared_attention.modules.ros4hri_persons.component:Ros4hriPersons",  # --persons-from ros4hri
    "geo": "shared_attention.modules.geo.component:Geo",
    "attention_behaviour": "shared_attention.modules.attention_behaviour.component:AttentionBehaviour",
    "head_ctrl": "shared_attention.modules.head_ctrl.component:HeadCtrl",
    "ros2": "shared_attention.modules.ros2.component:Ros2",  # off by default: launch --ros2
}

#: Start order of a launch: the hardware first, then perception, reasoning, behaviour, action.
LAUNCH_ORDER: tuple[str, ...] = ("sim", "mocap_client", "viman", "geo", "attention_behaviour", "head_ctrl")


def shell_class(name: str, table: dict[str, str] | None = None):
    table = table or COMPONENTS
    if name not in table:
        raise KeyError(f"unknown component {name!r} (known: {', '.join(table)})")
    module, _, cls = table[name].partition(":")
    return getattr(importlib.import_module(module), cls)
