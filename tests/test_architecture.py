"""Who may import whom (docs/ARCHITECTURE.md): the rules checked over the import graph.

Every ``import`` and ``from ... import`` of the project's own packages is read with ``ast`` (also
those inside functions), so that a wrong-way import fails CI, lazy or not.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: layer -> the layers it may import (besides itself). ``modules.<m>`` is one layer per module.
RULES: dict[str, set[str]] = {
    "interfaces": set(),
    "scene": {"interfaces"},
    "runtime": {"interfaces", "scene"},
    "modules": {"interfaces", "scene", "runtime"},  # never another module, never sim
    "sim": {"interfaces", "scene", "runtime"},
    "evaluation": {"interfaces", "scene", "runtime", "modules", "sim"},
    "bench": {"interfaces", "scene", "runtime", "modules", "sim", "evaluation"},
    "shared_attention": {"interfaces", "scene", "runtime", "modules", "sim", "evaluation", "bench"},
}
PACKAGES = set(RULES)


def layer_of(module: str) -> str:
    """``modules.geo.engine`` -> ``modules.geo``; ``runtime.cli`` -> ``runtime``."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "modules" and len(parts) > 1 else parts[0]


def allowed(importer: str, imported: str) -> bool:
    a, b = layer_of(importer), layer_of(imported)
    if a == b:
        return True
    return b.split(".")[0] in RULES[a.split(".")[0]] and not (a.startswith("modules.") and b.startswith("modules."))


def imports_of(source: str, module: str) -> list[tuple[int, str]]:
    """(line, imported module) for every import of our packages in ``source``."""
    out = []
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the importing package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.append((node.lineno, name))
    named = [(line, _short(name)) for line, name in out]
    return [(line, name) for line, name in named if name.split(".")[0] in PACKAGES]


def _short(name: str) -> str:
    """``shared_attention.runtime.cli`` -> ``runtime.cli``: the layers are the repository's folders."""
    head, _, rest = name.partition(".")
    return rest if head == "shared_attention" and rest.split(".")[0] in PACKAGES else name


def violations(files: dict[str, str]) -> list[str]:
    """Every import in ``files`` (module name -> source) that breaks a rule."""
    bad = []
    for module, source in sorted(files.items()):
        for line, name in imports_of(source, module):
            if not allowed(module, name):
                bad.append(f"{module.replace('.', '/')}.py:{line}: {layer_of(module)} may not import {name}")
    return bad


def project_files() -> dict[str, str]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            out[".".join(f.relative_to(ROOT).with_suffix("").parts)] = f.read_text()
    return out


def test_every_layer_imports_only_what_it_may():
    files = project_files()
    assert len(files) > 80, "the walk found too few files"
    assert violations(files) == []


def test_a_module_that_imports_sim_fails_the_rule():
    """A synthetic file: the rule must be able to fail."""
    bad = {
        "modules.geo.wrong": "import numpy\nfrom sim.world import load_scenario\n",
        "modules.viman.lazy": "def f():\n    import sim.camera_render\n",
        "modules.head_ctrl.peer": "from modules.geo.engine import GeoEngine\n",
        "runtime.upward": "from evaluation.monitor import Monitor\n",
        "scene.relative": "from ..runtime import clock\n",
        "interfaces.up": "import scene.robot\n",
    }
    found = violations(bad)
    assert len(found) == 6, found
    assert "modules/geo/wrong.py:2: modules.geo may not import sim.world" in found
    assert any("modules.head_ctrl may not import modules.geo.engine" in v for v in found)
    ok = {
        "modules.geo.fine": "from scene.robot import Robot\nfrom runtime.component import ComponentShell\n"
        "from modules.geo import attention\n",
        "evaluation.fine": "from sim.truth import TruthOracle\nfrom modules.geo.engine import GeoEngine\n",
    }
    assert violations(ok) == []
