"""The loop's processes refuse pandas (runtime/lean_imports.py): the refusal itself, on a stand-in name."""

from __future__ import annotations

import importlib
import sys

import pytest
from shared_attention.runtime.lean_imports import REFUSED, RefusedImport, refuse_imports


def test_a_refused_package_and_its_submodules_fail_to_import_and_others_do_not():
    finder = RefusedImport(("sa_refused_probe",))
    sys.meta_path.insert(0, finder)
    try:
        with pytest.raises(ModuleNotFoundError, match="not loaded by the loop's processes"):
            importlib.import_module("sa_refused_probe")
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module("sa_refused_probe.sub")
        assert finder.find_spec("sa_refused_probe_other") is None  # only the package named
        assert finder.find_spec("json") is None
    finally:
        sys.meta_path.remove(finder)


def test_nothing_is_refused_in_a_process_that_already_has_it():
    assert refuse_imports(("json",)) is False  # loaded: kept, no finder added
    assert not any(isinstance(f, RefusedImport) and "json" in f.names for f in sys.meta_path)
    assert REFUSED == ("pandas",)
