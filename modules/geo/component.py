"""The geo component: wires ``GeoEngine`` to ports, services and rerun.

In ports: ``head_pose`` (held per person, modules/geo/pose_slots.py), ``objects`` (ViMan),
``joint_state``. The ``assess`` task (30 Hz a person, or ``cycles_hz`` shared among the persons
when that is less) starts each cycle on the first head pose of a new slot of the stamp clock, so
that a replay assesses the same poses; each person's slots are shifted by a share of the period, so
that several persons' cycles interleave and a head target waits for one render, not everyone's. A
cycle applies the latest inputs, assesses the persons whose slot opened and publishes
``head_target`` (each person's attentional object and its centre, stamped with the head pose's
``stamp_ns``, so that latency is measurable from the marker frame; head_ctrl follows it while
attention_behaviour's behaviour is ``follow``) and ``events`` as soon as attention is decided,
then checks whether the robot shares it (renders of its cameras) and publishes ``attention`` and
``visibility`` (per agent). The ``place`` task answers ``visible_to`` (deferred off Zenoh's thread)
at a lower priority, on a snapshot of the world model and a twin of the renderer's scene, never
holding the assessment's lock while it renders; the placement search has a wall-time budget and
yields between candidates. A person's id image and masks go to rerun every ``rr_every``-th cycle
of theirs, and at most ``--rr-image-hz`` a person when images are reduced (the cameras' rate: a
viewer needs no more, and each is an id image and a mask per candidate). When the assessment
cannot keep its rate, it sheds rerun images, then slows the robot's-view check, never a person's
attention, and says so once (runtime/degrade.py).
Bad inputs are refused with a counted, logged error; the component keeps running."""

from __future__ import annotations

import queue
import threading
import time
from typing import TYPE_CHECKING

import msgspec
import rerun as rr  # already loaded by the shell (runtime/component.py): no cost at import
from shared_attention.interfaces.components import GEO
from shared_attention.interfaces.messages import HeadPose
from shared_attention.modules.geo.attention import AttentionConfig
from shared_attention.modules.geo.engine import GeoEngine, PersonCycle
from shared_attention.modules.geo.pose_slots import HeadPoseSlots
from shared_attention.modules.geo.stage_times import StageTimes
from shared_attention.modules.geo.world_model import GeoInputError
from shared_attention.runtime.component import ComponentShell, DeferredCall, ServiceError
from shared_attention.runtime.degrade import WINDOW_S, RateGovernor, Window
from shared_attention.runtime.recording import ImageRate, images_mode, log_every
from shared_attention.runtime.rerun_blueprint import AttentionLanes

if TYPE_CHECKING:
    from shared_attention.modules.geo.rerun_log import LogMemo

#: The placement search sleeps this long between candidates (it yields the processor and the GIL).
PLACE_YIELD_S = 0.002


def images_due(rate: ImageRate, every: int, cycles: dict[str, int], due: list[str], stamps: dict[str, int]) -> bool:
    """Whether a cycle of the persons ``due`` logs images: one's ``every``-th cycle (``cycles``:
    each person's count) that ``rate`` allows on its head pose's stamp (``stamps``)."""
    return every > 0 and any(cycles[name] % every == 0 and rate.due(name, stamps[name]) for name in due)


class Geo(ComponentShell):
    declaration = GEO

    @classmethod
    def preload(cls) -> None:
        from shared_attention.scene.gl import pyrender

        pyrender()

    def resolve_bounds(self) -> dict[str, float]:
        # the attentional cone lies within every person's field of view
        return {"fov_deg": min(p.fov_deg for p in self.knowledge.persons)}

    def setup(self) -> None:
        a = self.args
        k = self.knowledge
        cfg = AttentionConfig(
            mu=a.mu,
            dwell_s=a.dwell_s,
            cone_deg=a.cone_deg if a.cone_deg is not None else k.persons[0].cone_deg,
        )
        self.engine = GeoEngine(k, a.width, a.height, a.robot_width, a.robot_height, a.method, cfg, a.stale_s)
        for err in self.engine.mesh_errors:
            self.log.error("degenerate mesh left out: %s", err)
        self.info["mesh_errors"] = str(len(self.engine.mesh_errors))
        self._log_annotations()
        t0 = time.monotonic()
        try:
            self.engine.warm_up()  # before the liveliness token: alive means ready
        except Exception as e:  # a cold first cycle is slower, never wrong
            self.log.warning("warm-up render failed: %s", e)
        self.info["warm_up_s"] = f"{time.monotonic() - t0:.2f}"
        self._lock = threading.Lock()
        period_s = next(t.period_s for t in GEO.tasks if t.name == "assess")
        persons = tuple(p.name for p in self.knowledge.persons)
        slot_s = max(period_s, len(persons) / self.args.cycles_hz)  # each person's assessment period
        self._heads = HeadPoseSlots(int(slot_s * 1e9), persons)  # which poses to assess, whose cycle
        # the slots' own lock: a head pose is taken in at once, not after the decision that holds
        # ``_lock`` (Zenoh's callback thread blocked behind a render delays every input behind it)
        self._heads_lock = threading.Lock()
        self._cycle = 0
        self._person_cycles: dict[str, int] = {}  # person -> cycles that assessed them
        self._last_objects = None  # by identity, not seq: a restarted or raw publisher repeats seqs
        self._last_joint = None
        self._placer_mr = self.engine.mr.twin()  # visible_to's renders: its own poses, the same meshes
        self._place_calls = self.defer("visible_to")
        self._log_memo: dict[str, LogMemo] = {}  # person -> what went out to rerun last
        # a person's images: every rr_every-th cycle and, reduced, at most --rr-image-hz (the cameras' rate)
        self._image_rate = ImageRate.from_args(self.args)
        self._attention_lanes = AttentionLanes()  # GEO's lane of each person's attention timeline
        self._stages = StageTimes()  # where GEO's share of the latency goes (the state's info)
        self._took: dict[str, tuple[int, int, int]] = {}  # person -> pose sent, received, cycle start
        # when the loop cannot keep its rate: images first, then the robot's-view check (runtime/degrade.py)
        self._governor = RateGovernor(self.name)
        self._goal_hz, self._persons_n = 1.0 / slot_s, len(persons) or 1
        self._offered_n = self._decided_n = 0
        self._rate_window = (time.monotonic(), 0, 0)  # start s, decided, offered
        self._shared_last: dict[str, tuple[int, bool]] = {}  # person -> element, shared: carried between checks
        self.info["health"] = self._governor.health()

    # --- in ports (Zenoh thread: store only) -------------------------------------------------

    def on_head_pose(self, msg: HeadPose) -> None:
        with self._heads_lock:
            self._heads.offer(msg, self.clock.now_ns())
            self._offered_n += 1

    def due_assess(self) -> bool:
        with self._heads_lock:
            return self._heads.due()

    # --- services ------------------------------------------------------------------------------

    # (arguments arrive validated against interfaces/components.py: types, ranges, finite values)

    def _config(self, key: str, value: float | None) -> float:
        if value is not None:
            with self._lock:
                setattr(self.engine.config, key, value)
        return getattr(self.engine.config, key)

    def srv_mu(self, value: float | None):
        return self._config("mu", value)

    def srv_cone_deg(self, value: float | None):
        return self._config("cone_deg", value)

    def srv_dwell_s(self, value: float | None):
        return self._config("dwell_s", value)

    def srv_fixed_obstacles(self, value: tuple[str, ...] | None):
        if value is None:
            return self.engine.fixed_names()
        try:  # the names must be elements of the world model: run-time knowledge
            with self._lock:
                return self.engine.set_fixed(list(value))
        except GeoInputError as e:
            raise ServiceError(str(e)) from None

    def srv_what_does_agent_see(self, agent: str):
        vis = self.engine.latest_visibility.get(agent)
        if vis is None:
            known = sorted(self.engine.latest_visibility)
            raise ServiceError(f"no view of agent {agent!r} yet (agents seen: {known})")
        return msgspec.to_builtins(vis)

    def srv_visible_to(self, person: str, object: str, reach_m: float, suggest: bool) -> dict:
        """Run by the place task (deferred): the assess task keeps its lock and its period."""
        from shared_attention.modules.geo.visible_to import snapshot, visible_to

        with self._lock:  # the inputs now: a copy (microseconds), then no lock while rendering
            snap = snapshot(self.engine, self._placer_mr)
        t0 = time.monotonic()
        try:
            out = visible_to(
                snap, person, object, reach_m, suggest, self.args.place_budget_s, lambda: time.sleep(PLACE_YIELD_S)
            )
        except GeoInputError as e:
            raise ServiceError(f"visible_to: {e}") from None
        out["answer_s"] = time.monotonic() - t0
        self.info["visible_to_s"] = f"{out['answer_s']:.3f}"
        return out

    def task_place(self) -> None:
        """visible_to's calls, one at a time (nice +10, interfaces/components.py)."""
        while not self.stopping.is_set():
            try:
                call: DeferredCall = self._place_calls.get(timeout=0.2)
            except queue.Empty:
                continue
            self.answer_deferred(call)

    # --- the task --------------------------------------------------------------------------------

    def task_assess(self) -> None:
        start_ns = self.clock.now_ns()
        eng = self.engine
        objs = self.latest("objects")
        if objs is not None and objs is not self._last_objects:
            self._last_objects = objs
            for err in eng.on_objects(objs):
                self.reject("objects", err)
        js = self.latest("joint_state")
        if js is not None and js is not self._last_joint:
            self._last_joint = js
            try:
                eng.on_joint_state(js)
            except GeoInputError as e:
                self.reject("joint_state", str(e))
        with self._heads_lock:
            heads = self._heads.take()
        for msg, recv_ns in heads:
            try:
                eng.on_head_pose(msg, recv_ns)
                self._took[msg.person] = (msg.sent_ns, recv_ns, start_ns)
            except GeoInputError as e:
                self.reject("head_pose", str(e))
        self._cycle += 1
        if self._cycle % 30 == 0:  # which inputs have gone quiet (a lost host: runtime/deployment.py)
            stale = [p for p in ("head_pose", "objects", "joint_state") if self.latest_age_s(p) > eng.stale_s]
            self.info["stale_inputs"] = ",".join(stale) or "none"
        due = [m.person for m, _ in sorted(heads, key=lambda mr: mr[1])]  # the longest waiting first
        for name in due:  # the persons' cycles interleave: each person's own count paces its images
            self._person_cycles[name] = self._person_cycles.get(name, 0) + 1
        self._decided_n += len(due)
        self._judge_rate()
        every = log_every(self.args, self.args.rr_every)
        stamps = {m.person: m.stamp_ns for m, _ in heads}
        log_images = (
            self._governor.images
            and images_mode(self.args) != "off"
            and images_due(self._image_rate, every, self._person_cycles, due, stamps)
        )
        with self._lock:
            cycles = eng.decide(self.clock.now_ns(), masks=log_images, persons=due, decided=self._decided)
        if cycles:
            with self._lock:
                social = eng.interactions(cycles, max(c.attention.stamp_ns for c in cycles))
            for ev in social:
                self.publish("interactions", ev)
                self.log.info("%s %s: %s %s", ev.relation, ev.kind, ",".join(ev.persons), ev.target)
        for c in cycles:
            with self._lock:
                self._share(c)
            self.publish("attention", c.attention)
            if c.visibility is not None:
                self.publish("visibility", c.visibility)
                for a in c.robot_views:
                    vis = eng.latest_visibility.get(a.view.name)
                    if vis is not None:
                        self.publish("visibility", vis)
            self.info[f"attention/{c.person}"] = c.attention.name or "-"
            self.info[f"stale/{c.person}"] = str(c.attention.input_stale)
            try:
                self._log_rerun(c, log_images)
            except Exception as e:  # rerun must never stop the assessment
                self.log.warning("rerun logging failed: %s", e)
        if cycles and self.rr is not None and log_images:
            try:
                from shared_attention.modules.geo.rerun_log import log_joint_attention

                self.log_time(cycles[-1].attention.stamp_ns)
                log_joint_attention(self.rr, rr, eng)
            except Exception as e:  # rerun must never stop the assessment
                self.log.warning("rerun logging failed: %s", e)
        self.info["renders"] = str(eng.mr.renders)
        self.info["views_reused"] = f"{eng.views.reused}/{eng.views.reused + eng.views.rendered}"

    def _share(self, c: PersonCycle) -> None:
        """The robot's-view check, or its last answer for the same element while the governor
        slows the check down (the person's attention itself is decided every cycle)."""
        if self._governor.robot_view_due(self._person_cycles.get(c.person, 0)):
            self.engine.share(c)
            self._shared_last[c.person] = (c.attention.element_id, c.attention.shared)
            return
        last = self._shared_last.get(c.person)
        if last is not None and last[0] == c.attention.element_id:
            c.attention.shared = last[1]

    def _judge_rate(self) -> None:
        """Once a window: the governor's level from the decisions made and the poses offered; a
        change of health said once (the log, the state's ``health``, a rerun text log)."""
        now_s = time.monotonic()
        t0, decided0, offered0 = self._rate_window
        if now_s - t0 < WINDOW_S:
            return
        with self._heads_lock:
            offered = self._offered_n
        self._rate_window = (now_s, self._decided_n, offered)
        w = Window(now_s - t0, self._decided_n - decided0, offered - offered0, self._persons_n, self._goal_hz)
        line = self._governor.update(w)
        self.info["health"] = self._governor.health()
        if line is None:
            return
        self.log.warning("%s", line)
        if self.rr is not None:
            try:
                self.log_time(self.clock.now_ns())
                self.rr.log("health/geo", rr.TextLog(line, level=rr.TextLogLevel.WARN))
            except Exception as e:  # rerun must never stop the assessment
                self.log.warning("rerun logging failed: %s", e)

    def _decided(self, c: PersonCycle) -> None:
        """A person's head target and events, out as soon as that person is decided: the robot's
        view check and the other persons' renders are off their path."""
        if c.head_target is not None:
            self.publish("head_target", c.head_target)
            took = self._took.pop(c.person, None)
            if took is not None:
                self._stages.add(*took, c.head_target.sent_ns)
                if self._stages.added % 30 == 1:  # ~once a second a person: the window's percentiles
                    self.info.update(self._stages.info())
        for ev in c.events:
            self.publish("events", ev)
            self.log.info("attention %s: %s %s", c.person, ev.kind, ev.name)

    def _log_annotations(self) -> None:
        """Segmentation ids -> element names and colours, for every person's id image and masks."""
        from shared_attention.runtime.rerun_blueprint import (
            attention_path,
            attention_states,
            element_annotations,
            mask_annotations,
        )

        elements = list(self.engine.world.elements.values())
        ann = element_annotations((e.element_id, e.name, e.kind) for e in elements)
        self.rr.log("geo", ann, static=True)
        states = attention_states(e.name for e in elements)
        for p in self.knowledge.persons:
            self.rr.log(f"geo/{p.name}/masks", mask_annotations(), static=True)
            self.rr.log(attention_path(p.name, "geo"), states, static=True)

    def _log_rerun(self, c: PersonCycle, images: bool) -> None:
        from shared_attention.modules.geo.rerun_log import SCENE_EVERY, LogMemo, log_person_cycle

        if self.rr is None:
            return
        stamp_ns = c.attention.stamp_ns
        rec = _TimedStream(self, stamp_ns)
        scalars = self.scalars
        if scalars is not None:  # the plots' columns carry their own stamps: no timeline to set for them
            scalar = lambda path, value: scalars.add(path, stamp_ns, value)  # noqa: E731
        else:
            scalar = lambda path, value: rec.log(path, rr.Scalars(float(value)))  # noqa: E731
        memo = self._log_memo.setdefault(c.person, LogMemo())
        scene = self._person_cycles.get(c.person, self._cycle) % SCENE_EVERY == 0
        log_person_cycle(rec, rr, c, self.engine, images, memo, scene=scene, scalar=scalar)
        self._attention_lanes.log(rec, c.person, "geo", c.attention.name)


class _TimedStream:
    """The recording stream of one person's cycle: its stamp goes on the timeline at the first log
    call, not in every cycle (a cycle whose only news is a few plot points, sent as columns with
    their stamps, sets none: ~75 us a set)."""

    __slots__ = ("_shell", "_stamp_ns", "_set")

    def __init__(self, shell: ComponentShell, stamp_ns: int) -> None:
        self._shell, self._stamp_ns, self._set = shell, stamp_ns, False

    def log(self, *args, **kwargs) -> None:
        if not self._set:
            self._shell.log_time(self._stamp_ns)
            self._set = True
        self._shell.rr.log(*args, **kwargs)
