"""The documentation that the code generates or carries stays true: every module README's API block
is the contract's (interfaces/contract_doc.py), and the doctests of scene/transforms.py pass."""

from __future__ import annotations

import difflib
import doctest

import pytest
from shared_attention.interfaces import contract_doc
from shared_attention.interfaces.components import ALL_COMPONENTS, HEAD_CTRL
from shared_attention.scene import transforms


def test_every_readme_api_block_is_the_contracts():
    changed = contract_doc.drift()
    if changed:
        diff = "".join(
            "".join(difflib.unified_diff(old.splitlines(True), new.splitlines(True), str(path), "contract"))
            for path, (old, new) in changed.items()
        )
        pytest.fail(f"README API blocks differ from interfaces/components.py; run {contract_doc.WRITE_COMMAND}\n{diff}")
    assert contract_doc.main([]) == 0


def test_every_component_has_a_readme_with_its_block():
    for name in ALL_COMPONENTS:
        text = contract_doc.readme_path(name).read_text()
        assert text.count(contract_doc.BEGIN) == 1 and text.count(contract_doc.END) == 1, name
        assert f"shared-attention component {name} --scenario face_to_face" in text


def test_head_ctrls_block_has_every_port_and_service_of_its_contract():
    block = contract_doc.render(HEAD_CTRL)
    assert "| `behaviour` | BehaviourState | 30 Hz | attention_behaviour/behaviour |" in block
    assert "- `follow_latency(reset: bool = false) -> FollowLatency` (function)" in block
    assert "- `stop() -> HeadMode` (function): brake smoothly and hold the head there\n  - interrupts look_at" in block
    assert "| `--tolerance-deg` | float in (0, 45] deg | 0.2 |" in block
    assert "- `NeckLimits {pan_deg: [float, ...]," in block
    for p in (*HEAD_CTRL.inputs, *HEAD_CTRL.outputs, *HEAD_CTRL.services, *HEAD_CTRL.params, *HEAD_CTRL.tasks):
        assert p.name.replace("_", "-") in block or p.name in block, p.name


def test_a_drifted_block_is_found_and_rewritten(tmp_path, monkeypatch):
    for name in ALL_COMPONENTS:
        src = contract_doc.readme_path(name)
        dst = contract_doc.readme_path(name, tmp_path)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(src.read_text())
    head = contract_doc.readme_path("head_ctrl", tmp_path)
    head.write_text(head.read_text().replace("| `behaviour` | BehaviourState", "| `behavior` | BehaviourState"))
    monkeypatch.setattr(contract_doc, "ROOT", tmp_path)
    changed = contract_doc.drift(tmp_path)
    assert list(changed) == [head]
    assert contract_doc.main([]) == 1
    assert contract_doc.main(["--write"]) == 0
    assert contract_doc.drift(tmp_path) == {}
    head.write_text("# head_ctrl\n")
    assert contract_doc.main([]) == 2  # no block to write into: one line, exit 2


def test_a_readme_without_markers_is_refused_by_name():
    with pytest.raises(ValueError, match="x.md: no <!-- contract:begin -->"):
        contract_doc.replace_block("# title\n", "block", "x.md")


def test_bad_options_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        contract_doc.main(["--wrte"])
    assert e.value.code == 2
    assert "unrecognized arguments: --wrte" in capsys.readouterr().err


def test_the_transforms_doctests_pass():
    result = doctest.testmod(transforms, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 4 and result.failed == 0, result
