"""Reading YAML with errors that name the file, the line and the key.

``load_yaml`` returns a ``Node``: a view on a mapping or list that remembers where each value
stood in the file, so that a validation error can say ``face_to_face.yaml:42: objects[1].size:
expected 3 numbers, got 2``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class ScenarioError(ValueError):
    def __init__(self, file: str, line: int | None, key: str, message: str):
        where = f"{file}:{line}" if line else file
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")
        self.file, self.line, self.key, self.message = file, line, key, message


class Node:
    """A YAML value with its position; mappings and lists give child nodes."""

    def __init__(self, value: Any, file: str, line: int | None, path: str, lines: dict[str, int]):
        self.value, self.file, self.line, self.path, self._lines = value, file, line, path, lines

    def error(self, message: str, key: str | None = None) -> ScenarioError:
        path = self._join(key) if key is not None else self.path
        return ScenarioError(self.file, self._lines.get(path, self.line), path, message)

    def _join(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def child(self, key: str | int) -> Node:
        path = self._join(key)
        return Node(self.value[key], self.file, self._lines.get(path, self.line), path, self._lines)

    def has(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def mapping(self, key: str, required: bool = True) -> Node | None:
        node = self._get(key, required)
        if node is not None and not isinstance(node.value, dict):
            raise node.error(f"expected a mapping, got {type(node.value).__name__}")
        return node

    def items(self, key: str, required: bool = True) -> list[Node]:
        node = self._get(key, required)
        if node is None:
            return []
        if not isinstance(node.value, list):
            raise node.error(f"expected a list, got {type(node.value).__name__}")
        return [node.child(i) for i in range(len(node.value))]

    def keys(self) -> list[str]:
        return list(self.value)

    def str(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        node = self._get(key, default is None)
        if node is None:
            return default  # type: ignore[return-value]
        if not isinstance(node.value, str):
            raise node.error(f"expected text, got {node.value!r}")
        if choices and node.value not in choices:
            raise node.error(f"{node.value!r} is not one of {', '.join(choices)}")
        return node.value

    def num(self, key: str, default: float | None = None, lo: float = -math.inf, hi: float = math.inf) -> float:
        node = self._get(key, default is None)
        if node is None:
            return float(default)  # type: ignore[arg-type]
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise node.error(f"expected a finite number, got {v!r}")
        if not lo <= v <= hi:
            raise node.error(f"{v} is outside [{lo}, {hi}]")
        return float(v)

    def int(self, key: str, default: int | None = None, lo: int = -(2**31), hi: int = 2**31) -> int:
        node = self._get(key, default is None)
        if node is None:
            return int(default)  # type: ignore[arg-type]
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise node.error(f"expected an integer, got {v!r}")
        if not lo <= v <= hi:
            raise node.error(f"{v} is outside [{lo}, {hi}]")
        return v

    def bool(self, key: str, default: bool | None = None) -> bool:
        node = self._get(key, default is None)
        if node is None:
            return bool(default)
        if not isinstance(node.value, bool):
            raise node.error(f"expected true or false, got {node.value!r}")
        return node.value

    def vec(self, key: str, n: int, default: list[float] | None = None) -> list[float]:
        node = self._get(key, default is None)
        if node is None:
            return list(default)  # type: ignore[arg-type]
        v = node.value
        ok = (
            isinstance(v, list)
            and len(v) == n
            and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        )
        if not ok:
            raise node.error(f"expected {n} finite numbers, got {v!r}")
        return [float(x) for x in v]

    def check_keys(self, allowed: set[str]) -> None:
        for k in self.value:
            if k not in allowed:
                raise self.error(f"unknown key (allowed: {', '.join(sorted(allowed))})", str(k))

    def _get(self, key: str, required: bool) -> Node | None:
        if not isinstance(self.value, dict):
            raise self.error(f"expected a mapping, got {type(self.value).__name__}")
        if key not in self.value or self.value[key] is None:
            if required:
                raise self.error("missing", key)
            return None
        return self.child(key)


def load_yaml(path: str | Path) -> Node:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(str(path), None, "", f"cannot read: {e.strerror}") from None
    return parse_yaml(text, str(path))


def parse_yaml(text: str, file: str = "<string>") -> Node:
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = mark.line + 1 if mark else None
        raise ScenarioError(file, line, "", f"not valid YAML: {getattr(e, 'problem', e)}") from None
    if root is None:
        raise ScenarioError(file, None, "", "empty file")
    lines: dict[str, int] = {}
    value = _to_python(root, "", lines, file)
    return Node(value, file, 1, "", lines)


def _to_python(node: yaml.Node, path: str, lines: dict[str, int], file: str) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for k, v in node.value:
            key = str(k.value)
            if key in out:
                raise ScenarioError(file, k.start_mark.line + 1, _join(path, key), "duplicate key")
            out[key] = _to_python(v, _join(path, key), lines, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_python(v, f"{path}[{i}]", lines, file) for i, v in enumerate(node.value)]
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_object(node)
    finally:
        loader.dispose()


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else str(key)
