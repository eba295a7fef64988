"""The module READMEs' API blocks, generated from the contract (interfaces/components.py), as
GenoM generates its documentation from the ``.gen``: the text between ``<!-- contract:begin -->``
and ``<!-- contract:end -->`` is rewritten here and nowhere else.

The block follows a fixed shape: ports in and out with types and rates, services with their
arguments, returns, throws and interrupts, attributes, parameters with type, bounds and default,
tasks, the records the services return, and how to run the component alone.

    python -m shared_attention.interfaces.contract_doc            # check: exit 1 and a diff on drift
    python -m shared_attention.interfaces.contract_doc --write    # rewrite the blocks
"""

from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from shared_attention.interfaces.components import ALL_COMPONENTS
from shared_attention.interfaces.declaration import Component, Service, record_text, type_text

BEGIN = "<!-- contract:begin -->"
END = "<!-- contract:end -->"
#: The command that rewrites the blocks, as the drift message and the blocks quote it.
WRITE_COMMAND = "python -m shared_attention.interfaces.contract_doc --write"
ROOT = Path(__file__).resolve().parents[1]


def readme_path(component: str, root: Path | None = None) -> Path:
    """Where a component's README is: ``sim/README.md`` for the simulator, else its module's."""
    return (root or ROOT) / ("sim" if component == "sim" else f"modules/{component}") / "README.md"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ") or " "


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return out + ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]


def _rate(rate_hz: float | None) -> str:
    return f"{rate_hz:g} Hz" if rate_hz else "on event"


def _upstream(c: Component) -> list[str]:
    """The components whose out ports feed ``c`` by default, transitively, in contract order."""
    need, todo = {c.name}, [c]
    while todo:
        for p in todo.pop().inputs:
            src = p.default_source.partition("/")[0]
            if src in ALL_COMPONENTS and src not in need:
                need.add(src)
                todo.append(ALL_COMPONENTS[src])
    return [name for name in ALL_COMPONENTS if name in need]


def _service_lines(s: Service) -> list[str]:
    args = ", ".join(str(a) for a in s.args)
    out = [f"- `{s.name}({args}) -> {type_text(s.returns)}` ({s.kind}){': ' + s.doc if s.doc else ''}"]
    out += [f"  - throws {t.kind}: {t.when}" for t in s.throws]
    if s.interrupts:
        out.append(f"  - interrupts {', '.join(s.interrupts)}")
    return out


def render(c: Component) -> str:
    """The API block of component ``c`` (markdown, between the markers)."""
    lines = [BEGIN, f"<!-- generated from interfaces/components.py by `{WRITE_COMMAND}` -->", "", "## API", ""]
    lines += [f"`{c.name}`: {c.doc}.", ""]
    if c.inputs:
        rows = [(f"`{p.name}`", p.type.__name__, _rate(p.rate_hz), p.default_source, p.doc) for p in c.inputs]
        lines += ["**Ports in**", "", *_table(("port", "type", "rate", "default source", "what"), rows), ""]
    outs = [(f"`{p.name}`", p.type.__name__, _rate(p.rate_hz), p.doc) for p in c.outputs]
    outs.append(("`state`", "ComponentState", "1 Hz", "tasks, ports, activities (every component)"))
    lines += ["**Ports out**", "", *_table(("port", "type", "rate", "what"), outs), ""]
    attrs = [s for s in c.services if s.kind == "attribute" and [a.name for a in s.args] == ["value"]]
    others = [s for s in c.services if s not in attrs]
    if others:
        lines += ["**Services** (an activity's return is its result, read with `activity_status`)", ""]
        lines += [ln for s in others for ln in _service_lines(s)] + [""]
    if attrs:
        params = {p.name: p for p in c.params}
        rows = []
        for s in attrs:
            start = params.get(s.name)
            at_start = f"`--{s.name.replace('_', '-')}`" if start is not None else ""
            throws = "; ".join(f"{t.kind}: {t.when}" for t in s.throws)
            rows.append((f"`{s.name}`", str(s.args[0].type), type_text(s.returns), at_start, throws, s.doc))
        header = ("attribute", "type", "reads", "at start", "throws", "what")
        lines += ["**Attributes** (no value reads, a value sets)", "", *_table(header, rows), ""]
    lines += ["Every component also has `describe`, `connect_port`, `activity_status`, `interrupt` and `kill`.", ""]
    if c.params:
        rows = []
        for p in c.params:
            kind, _, dflt = str(p).split(": ", 1)[1].partition(" = ")
            kind = kind.removesuffix(" (optional)")
            rows.append((f"`--{p.name.replace('_', '-')}`", kind, dflt or "none", p.doc))
        lines += ["**Parameters**", "", *_table(("option", "type", "default", "what"), rows), ""]
    if c.tasks:
        rows = [(f"`{t.name}`", t.schedule(), t.doc) for t in c.tasks]
        lines += ["**Tasks**", "", *_table(("task", "runs", "what"), rows), ""]
    records = c.records()
    if records:
        lines += ["**Records** (`?`: a key that may be absent)", ""]
        lines += [f"- `{record_text(r)}`" for r in records] + [""]
    upstream = ",".join(_upstream(c))
    lines += [
        "**Run it alone**",
        "",
        "```",
        "# with the components that feed it",
        f"shared-attention launch face_to_face --components {upstream} --duration 30",
        "# in the foreground, against a running router (its options: --help)",
        f"shared-attention component {c.name} --scenario face_to_face",
        "# its contract, from the running component",
        f"shared-attention call {c.name} describe",
        "```",
        END,
    ]
    return "\n".join(lines)


def replace_block(text: str, block: str, where: str = "README") -> str:
    """``text`` with the part between the markers (included) replaced by ``block``."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"{where}: no {BEGIN} ... {END} block")
    return text[:i] + block + text[j + len(END) :]


def drift(root: Path | None = None) -> dict[Path, tuple[str, str]]:
    """README -> (its text, its text with the generated blocks) for every README that differs."""
    root = root or ROOT
    out = {}
    for name, c in ALL_COMPONENTS.items():
        path = readme_path(name, root)
        if not path.is_file():
            raise ValueError(f"{path.relative_to(root)}: missing (component {name})")
        text = path.read_text()
        new = replace_block(text, render(c), str(path.relative_to(root)))
        if new != text:
            out[path] = (text, new)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m shared_attention.interfaces.contract_doc",
        description="check (default) or rewrite the modules' README API blocks from the contract",
    )
    ap.add_argument("--write", action="store_true", help="rewrite the blocks that differ")
    args = ap.parse_args(argv)
    try:
        changed = drift()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for path, (old, new) in changed.items():
        rel = str(path.relative_to(ROOT))  # the repository's, or a test's copy
        if args.write:
            path.write_text(new)
            print(f"wrote {rel}")
        else:
            diff = difflib.unified_diff(old.splitlines(True), new.splitlines(True), rel, f"{rel} (contract)")
            sys.stdout.writelines(diff)
    if changed and not args.write:
        print(f"{len(changed)} README(s) differ from the contract: run {WRITE_COMMAND}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
