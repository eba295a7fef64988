"""What a scenario named on the command line is: a built-in name, a YAML file, or ``random:SEED[:N[:P]]``
(N objects, default 4; P acting persons, default 1).

A random scene is generated (sim/random_scene.py) into the run directory, so that every component
of the session, and a later replay, reads the same file.
"""

from __future__ import annotations

from pathlib import Path


def parse_random(spec: str) -> tuple[int, int] | tuple[int, int, int] | None:
    """(seed, object count) of ``random:SEED[:N]``, (seed, objects, persons) of
    ``random:SEED[:N]:P`` with P > 1 (N may be empty: 4); ``random+requests:...`` is the same scene
    with a robot request; None for any other spec."""
    if not spec.startswith(("random:", "random+requests:")):
        return None
    parts = spec.split(":")
    try:
        seed = int(parts[1])
        n = int(parts[2]) if len(parts) > 2 and parts[2] else 4
        persons = int(parts[3]) if len(parts) > 3 else 1
    except (IndexError, ValueError):
        raise ValueError(f"scenario {spec!r}: expected random:SEED[:N_OBJECTS[:PERSONS]] with whole numbers") from None
    if len(parts) > 4 or n < 1 or not 1 <= persons <= 3:
        raise ValueError(f"scenario {spec!r}: expected random:SEED[:N_OBJECTS[:PERSONS]], N_OBJECTS >= 1, PERSONS 1-3")
    return (seed, n) if persons == 1 else (seed, n, persons)


def scenario_name(spec: str) -> str:
    """The name a run directory and an eval row use: ``random-SEED-N`` or the file's stem."""
    rnd = parse_random(spec)
    if rnd is None:
        return Path(spec).stem
    name = f"random-{rnd[0]}-{rnd[1]}" + (f"-p{rnd[2]}" if len(rnd) > 2 else "")
    return name + ("-requests" if spec.startswith("random+requests:") else "")


def resolve_scenario(spec: str, run_dir: Path) -> str:
    """The scenario file or built-in name the components load; a random scene is written first."""
    rnd = parse_random(spec)
    if rnd is None:
        return spec
    from shared_attention.sim.random_scene import random_scenario

    path = Path(run_dir) / "scenario.yaml"
    path.write_text(random_scenario(*rnd, requests=spec.startswith("random+requests:")))
    return str(path)
