"""A minimal component: one in port, one out port, one service; the contract first, then the code.

It reads the neck's joint state and publishes the angles times a gain, an attribute. From the
repository root, beside the simulator:

    shared-attention launch face_to_face --duration 30 --components sim,minimal=examples.minimal_component:Minimal
    shared-attention call minimal gain 2.0
"""

from shared_attention.interfaces.declaration import Component, Float, InPort, OutPort, Task, attribute
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.component import ComponentShell

MINIMAL = Component(
    name="minimal",
    doc="the neck's joint angles times a gain",
    inputs=(InPort("joint_state", JointState, "sim/joint_state"),),
    outputs=(OutPort("scaled", JointState),),
    services=(attribute("gain", Float(gt=0), doc="the factor applied to every angle"),),
    tasks=(Task("scale", None, triggers=("joint_state",)),),
)


class Minimal(ComponentShell):
    declaration = MINIMAL
    gain = 1.0

    def task_scale(self) -> None:
        msg = self.latest("joint_state")  # the newest sample: the task runs when one arrives
        q, dq = [self.gain * x for x in msg.position_rad], [self.gain * x for x in msg.velocity_rad_s]
        self.publish("scaled", JointState(stamp_ns=msg.stamp_ns, names=msg.names, position_rad=q, velocity_rad_s=dq))

    def srv_gain(self, value: float | None) -> float:
        if value is not None:
            self.gain = value
        return self.gain
