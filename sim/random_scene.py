"""Random scenes: ``random_scenario(seed, n_objects) -> str``, YAML that loads like any scenario.

The environment, robot and person are face_to_face's; ``n_objects`` boxes and cylinders of
random size and colour stand on the table without overlapping, about a third of them hidden from
the person behind a taller one placed on the person's side of it; every object carries a
tag36h11 tag on its robot-facing side (for a hiding one, on the band of that side above the
hidden one), and a scene is redrawn until the robot's cameras see every tag at the initial neck
angles, none of its edges shorter than 14 px. The gaze plan visits random objects. Each gaze entry carries the
``expect`` that the truth (sim/truth.py, played offline with the neck at its initial angles) gives
over its hold, when the truth's ``attended`` and ``instant`` both hold one value there (no close
call); a random scene's expect is thus the truth's own, not an independent statement.

With ``requests``, the person responds to the robot's gaze (``responds_to_gaze``) and, after the
gaze plan, the timeline asks the robot to direct the person to a random object; its ``expect`` is
the truth's: ``succeeded`` when the person would see the object from where they are (Watch >= mu
with their head turned to it, by ray casting), else ``not_visible`` (with ``hidden_by`` the taller
object placed in front of it, when the scene placed one).
"""

from __future__ import annotations

import numpy as np
from shared_attention.scene.scenario import BUILTIN_DIR
from shared_attention.sim.expect import hold_windows
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.tag_check import tag_views
from shared_attention.sim.truth import SceneMeshes, TruthOracle, truth_timeline
from shared_attention.sim.world import parse_scenario

TABLE_X = (0.45, 1.05)  # usable table area (world), the table being face_to_face's
TABLE_Y = (-0.40, 0.40)
TABLE_TOP_Z = 0.74


def _base_knowledge(persons: int = 1) -> str:
    """face_to_face's environment, robot and person; with ``persons`` > 1, three_people's first
    ``persons`` persons (their caps separable: alice across the table, bob and carol at its sides)."""
    text = (BUILTIN_DIR / "face_to_face.yaml").read_text()
    if persons == 1:
        return text[text.index("knowledge:") : text.index("  objects:\n")]
    multi = (BUILTIN_DIR / "three_people.yaml").read_text()
    block = multi[multi.index("  persons:\n") + len("  persons:\n") : multi.index("  objects:\n")]
    entries = ["    - name:" + e for e in block.split("    - name:")[1:]]
    return text[text.index("knowledge:") : text.index("  persons:\n")] + "  persons:\n" + "".join(entries[:persons])


def _draw(rng: np.random.Generator, n: int) -> list[dict]:
    objs: list[dict] = []
    for i in range(n):
        for _ in range(200):
            hide = bool(objs) and rng.random() < 0.35
            shape = "cylinder" if rng.random() < 0.4 else "box"
            if hide:  # a tall object on the person's (+x) side of an existing one
                base = objs[int(rng.integers(len(objs)))]
                d, w, h = (
                    rng.uniform(0.08, 0.14),
                    rng.uniform(0.18, 0.30),
                    base["size"][2] + rng.uniform(0.10, 0.16),
                )
                x = base["x"] + base["size"][0] / 2 + d / 2 + rng.uniform(0.03, 0.06)
                y = base["y"] + rng.uniform(-0.03, 0.03)
                shape = "box"
            else:
                d = w = rng.uniform(0.05, 0.10) if shape == "cylinder" else 0.0
                if shape == "box":
                    d, w = rng.uniform(0.06, 0.16), rng.uniform(0.06, 0.20)
                h = rng.uniform(0.05, 0.16)
                x, y = rng.uniform(*TABLE_X), rng.uniform(*TABLE_Y)
            if shape == "cylinder":
                w = d
            lo_x, hi_x = x - d / 2, x + d / 2
            if lo_x < TABLE_X[0] - 0.05 or hi_x > TABLE_X[1] + 0.05 or abs(y) + w / 2 > TABLE_Y[1] + 0.05:
                continue
            if any(
                abs(x - o["x"]) < (d + o["size"][0]) / 2 + 0.02 and abs(y - o["y"]) < (w + o["size"][1]) / 2 + 0.02
                for o in objs
            ):
                continue
            if hide:
                base["hidden_by"] = f"obj{i + 1}"
            objs.append(
                {
                    "name": f"obj{i + 1}",
                    "id": i + 1,
                    "shape": shape,
                    "size": [d, w, h],
                    "x": x,
                    "y": y,
                    "tag_face": "-x",
                    # a hiding object's tag sits on its robot-facing side, above the hidden one
                    "tag_band": (base["size"][2], h) if hide else (0.0, h),
                    "colour": [float(c) for c in rng.uniform(0.1, 0.95, 3)],
                }
            )
            break
    return objs


def _yaml(
    seed: int, objs: list[dict], gazes: list[dict], duration_s: float, persons: int = 1, request: dict | None = None
) -> str:
    tail = f"_p{persons}" if persons > 1 else ""
    lines = [
        f"# random scene, seed {seed}, {len(objs)} objects{f', {persons} acting persons' if persons > 1 else ''}"
        " (sim/random_scene.py)",
        f"name: random_{seed}_{len(objs)}{tail}",
        "description: a random table-top scene",
        "",
        _base_knowledge(persons),
    ]
    lines.append("  objects:")
    for o in objs:
        d, w, h = o["size"]
        lo, hi = o["tag_band"]
        tag = round(min(0.08, 0.75 * min(w, hi - lo)), 3)
        up = (lo + hi) / 2.0 - h / 2.0  # the band's middle, from the face's centre
        lines += [
            f"    - name: {o['name']}",
            f"      id: {o['id']}",
            f"      shape: {o['shape']}",
            f"      size: [{d:.3f}, {w:.3f}, {h:.3f}]",
            "      colour: [{:.2f}, {:.2f}, {:.2f}]".format(*o["colour"]),
            f'      tags: [{{family: tag36h11, id: {o["id"]}, size_m: {tag}, face: "{o["tag_face"]}", '
            f"offset_m: [0.0, {up:.4f}]}}]",
        ]
    lines += [
        "",
        "world:",
        f"  seed: {seed}",
        f"  duration_s: {duration_s:.1f}",
        "  robot: {pan_deg: 0.0, tilt_deg: 32.0}",
        "  objects:",
    ]
    for o in objs:
        lines.append(
            f"    {o['name']}: {{position: [{o['x']:.4f}, {o['y']:.4f}, "
            f"{TABLE_TOP_Z + o['size'][2] / 2 + 0.0005:.4f}], yaw_deg: 0}}"
        )
    lines += ["  person: alice"]
    if request is not None:
        lines.append("  responds_to_gaze: {probability: 1.0, latency_s: [0.4, 1.2], hold_s: 4.0}")
    lines += ["  timeline:"]
    for g in gazes:
        expect = f", expect: {g['expect'] or 'none'}" if "expect" in g else ""
        who = f"person: {g['person']}, " if g.get("person", "alice") != "alice" else ""
        lines.append(f"    - {{{who}at_s: {g['at_s']:.2f}, look_at: {g['target']}, hold_s: {g['hold_s']:.2f}{expect}}}")
    if request is not None:
        extra = f", hidden_by: {request['hidden_by']}" if request.get("hidden_by") else ""
        expect = f", expect: {request['expect']}" if request.get("expect") else ""
        lines.append(
            f"    - {{at_s: {request['at_s']:.2f}, request: {{direct_attention: {{person: alice, "
            f"object: {request['object']}, timeout_s: {request['timeout_s']:.1f}}}}}{expect}{extra}}}"
        )
    return "\n".join(lines) + "\n"


#: A random request's timeout (s), and the scene's time after it.
REQUEST_TIMEOUT_S = 6.0
REQUEST_TAIL_S = 2.0


def _request(rng: np.random.Generator, objs: list[dict], at_s: float, sc, player) -> dict:
    """A direct_attention request for a random object, its expect decided by the truth."""
    from shared_attention.sim.gaze_response import visible_if_looked_at

    o = objs[int(rng.integers(len(objs)))]
    ts = sc.world.truth
    oracle = TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
    seen = visible_if_looked_at(
        oracle, sc.knowledge.person("alice"), player.state(at_s), o["name"], sc.world.pan_rad, sc.world.tilt_rad
    )
    return {
        "at_s": at_s,
        "object": o["name"],
        "timeout_s": REQUEST_TIMEOUT_S,
        "expect": "succeeded" if seen else "not_visible",
        "hidden_by": None if seen else o.get("hidden_by"),
    }


def _gaze_plan(
    rng: np.random.Generator, objs: list[dict], person: str, t_end: float | None = None
) -> tuple[list[dict], float]:
    """A random gaze plan (3 to 6 objects) from 1 s, within ``t_end`` when given; and its end."""
    t, gazes = 1.0 + (float(rng.uniform(0.0, 1.5)) if t_end else 0.0), []
    for _ in range(int(rng.integers(3, 7))):
        g = {
            "at_s": t,
            "target": objs[int(rng.integers(len(objs)))]["name"],
            "hold_s": float(rng.uniform(1.5, 4.0)),
            "person": person,
        }
        if t_end is not None and t + 0.6 + g["hold_s"] > t_end:
            break
        gazes.append(g)
        t += 0.6 + g["hold_s"] + float(rng.uniform(0.0, 1.5))
    return gazes, t


def random_scenario(seed: int, n_objects: int, persons: int = 1, requests: bool = False) -> str:
    """YAML text of a random scene (knowledge and world) with its ground-truth expectations; with
    ``persons`` > 1, bob (and carol) act too, each on a random gaze plan of their own; with
    ``requests``, alice responds to the robot's gaze and the scene ends with a direct_attention request."""
    if not 1 <= n_objects <= 40:
        raise ValueError(f"n_objects must be in [1, 40], got {n_objects}")
    if not 1 <= persons <= 3:
        raise ValueError(f"persons must be in [1, 3], got {persons}")
    rng = np.random.default_rng(seed)
    for _ in range(50):
        objs = _draw(rng, n_objects)
        if len(objs) < n_objects:
            continue
        gazes, t = _gaze_plan(rng, objs, "alice")
        for who in ("bob", "carol")[: persons - 1]:
            gazes += _gaze_plan(rng, objs, who, t)[0]
        sc = parse_scenario(_yaml(seed, objs, gazes, t + 1.0, persons), f"<random {seed}>")
        player = WorldPlayer(sc.knowledge, sc.world)
        meshes = SceneMeshes(sc.knowledge)
        views = tag_views(meshes, player.state(0.0), sc.world.pan_rad, sc.world.tilt_rad)
        if not all(v.seen and v.min_side_px >= 14.0 for v in views):
            continue
        ts = sc.world.truth
        oracle = TruthOracle(sc.knowledge, ts.mu, ts.width, ts.height, ts.dwell_s)
        index = {g.index: k for k, g in enumerate(sc.world.gazes)}
        for who in player.acting:
            ticks = truth_timeline(oracle, player, person=who)
            for g, t0, t1 in hold_windows(player, ts.dwell_s, who):
                k = index[g.index]
                during = [x for x in ticks if t0 <= x.t_s <= t1]
                values = {(x.attended, x.instant) for x in during}
                if len(values) == 1 and len({*next(iter(values))}) == 1:
                    gazes[k]["expect"] = during[0].attended
        if not requests:
            return _yaml(seed, objs, gazes, t + 1.0, persons)
        at = t + 0.5
        req = _request(rng, objs, at, sc, player)
        return _yaml(seed, objs, gazes, at + REQUEST_TIMEOUT_S + REQUEST_TAIL_S, persons, req)
    raise RuntimeError(f"no random scene with {n_objects} objects whose tags the robot sees (seed {seed})")
