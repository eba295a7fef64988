"""What a scenario named on the command line is: a built-in name, a YAML file, or ``random:SEED[:N]``.

A random scene is generated (sim/random_scene.py) into the run directory, so that every component
of the session, and a later replay, reads the same file.
"""

from __future__ import annotations

from pathlib import Path


def parse_random(spec: str) -> tuple[int, int] | None:
    """(seed, object count) of ``random:SEED[:N]`` (or ``random+requests:...``, a random scene
    with a robot request); None for any other spec."""
    if not spec.startswith(("random:", "random+requests:")):
        return None
    parts = spec.split(":")
    try:
        seed = int(parts[1])
        n = int(parts[2]) if len(parts) > 2 else 4
    except (IndexError, ValueError):
        raise ValueError(f"scenario {spec!r}: expected random:SEED[:N_OBJECTS] with whole numbers") from None
    if len(parts) > 3 or n < 1:
        raise ValueError(f"scenario {spec!r}: expected random:SEED[:N_OBJECTS], N_OBJECTS >= 1")
    return seed, n


def scenario_name(spec: str) -> str:
    """The name a run directory and an eval row use: ``random-SEED-N`` or the file's stem."""
    rnd = parse_random(spec)
    if rnd is None:
        return Path(spec).stem
    return f"random-{rnd[0]}-{rnd[1]}" + ("-requests" if spec.startswith("random+requests:") else "")


def resolve_scenario(spec: str, run_dir: Path) -> str:
    """The scenario file or built-in name the components load; a random scene is written first."""
    rnd = parse_random(spec)
    if rnd is None:
        return spec
    from sim.random_scene import random_scenario

    path = Path(run_dir) / "scenario.yaml"
    path.write_text(random_scenario(*rnd, requests=spec.startswith("random+requests:")))
    return str(path)
