"""The knob table (interfaces/knobs.py): every ``SA_*`` name in the code is listed, none listed is dead."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from shared_attention.interfaces import knobs

ROOT = Path(__file__).resolve().parents[1]
#: the folders whose files are the code (tests included: they read the test knobs)
CODE_DIRS = ("interfaces", "runtime", "scene", "sim", "modules", "evaluation", "bench", "shared_attention", "tests")
NAME = re.compile(r"\bSA_[A-Z0-9_]*[A-Z0-9]\b")


def code_files() -> list[Path]:
    files = [ROOT / "Makefile", ROOT / ".ci" / "run"]
    for d in CODE_DIRS:
        files += [p for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".sh", ".yaml") and p.is_file()]
    return [f for f in files if f.exists() and f.name != "knobs.py" and f.name != Path(__file__).name]


def names_in_code() -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for f in code_files():
        for name in set(NAME.findall(f.read_text(errors="replace"))):
            found.setdefault(name, []).append(str(f.relative_to(ROOT)))
    return found


def test_every_sa_name_in_the_code_is_in_the_table():
    unlisted = {n: files for n, files in names_in_code().items() if n not in knobs.KNOBS}
    assert not unlisted, f"SA_* names missing from interfaces/knobs.py KNOBS: {unlisted}"


def test_every_knob_in_the_table_is_used_somewhere():
    dead = set(knobs.KNOBS) - set(names_in_code())
    assert not dead, f"knobs listed but read nowhere: {sorted(dead)}"


def test_the_dead_knobs_are_gone():
    assert "SA_SWITCH_INTERVAL_MS" not in knobs.KNOBS and "SA_ROUTER_RATE_FACTOR" not in knobs.KNOBS
    assert "SA_SWITCH_INTERVAL_MS" not in names_in_code()


def test_the_stated_defaults_are_the_code_defaults():
    from shared_attention.interfaces.keys import DEFAULT_NAMESPACE
    from shared_attention.interfaces.messages import STAMP_WINDOW_NS
    from shared_attention.runtime.priority import LOOP_NICENESS
    from shared_attention.runtime.recording import DEFAULT_SEGMENT_S
    from shared_attention.runtime.timesync import DEFAULT_BOUND_MS
    from shared_attention.runtime.zenoh_session import DEFAULT_ROUTER

    k = knobs.KNOBS
    assert k["SA_NAMESPACE"].default == DEFAULT_NAMESPACE
    assert int(k["SA_LOOP_NICENESS"].default) == LOOP_NICENESS
    assert float(k["SA_SEGMENT_S"].default) == DEFAULT_SEGMENT_S
    assert float(k["SA_CLOCK_BOUND_MS"].default) == DEFAULT_BOUND_MS
    assert int(k["SA_STAMP_WINDOW_S"].default) * 10**9 == STAMP_WINDOW_NS
    assert DEFAULT_ROUTER in k["SA_ROUTER"].default


def test_value_reads_the_environment_and_refuses_an_unlisted_name():
    assert knobs.value("SA_NAMESPACE", {"SA_NAMESPACE": " lab2 "}) == "lab2"
    assert knobs.value("SA_NAMESPACE", {"SA_NAMESPACE": "  "}) is None
    assert knobs.value("SA_NAMESPACE", {}) is None
    with pytest.raises(KeyError, match="SA_NOT_A_KNOB"):
        knobs.value("SA_NOT_A_KNOB", {})


def test_the_namespace_is_read_through_the_table(monkeypatch):
    from shared_attention.interfaces import keys

    monkeypatch.setenv("SA_NAMESPACE", "lab2")
    assert keys.namespace() == "lab2"
    monkeypatch.delenv("SA_NAMESPACE")
    assert keys.namespace() == keys.DEFAULT_NAMESPACE


def test_the_markdown_table_lists_the_user_knobs_only_by_default():
    text = knobs.markdown_table()
    rows = [line for line in text.splitlines()[2:] if line.startswith("| `")]
    users = [k.name for k in knobs.KNOBS.values() if k.scope == "user"]
    assert [r.split("`")[1] for r in rows] == users
    assert "SA_CLOCK_SCALE" not in text
    assert "SA_CLOCK_SCALE" in knobs.markdown_table(("user", "internal"))
    with pytest.raises(ValueError, match="scopes"):
        knobs.markdown_table(("everyone",))
    with pytest.raises(ValueError, match="scope"):
        knobs.Knob("SA_X", "x", "", "nobody")
