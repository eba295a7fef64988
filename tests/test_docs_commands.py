"""Every command that README.md and docs/*.md show in a shell block runs as written, at least its help.

Fenced blocks marked ``sh``, ``bash``, ``console``, ``shell`` or unmarked are read; a line that starts
(after an optional ``$ `` prompt, a ``host$ `` prompt or ``.venv/bin/``) with ``shared-attention`` or
``make`` is a command. ``shared-attention CMD [SUB] --help`` must exit 0, so an unknown command or
bench fails; ``make -n TARGET`` must succeed.
"""

from __future__ import annotations

import functools
import json
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Info strings of the fenced blocks that hold shell commands.
SHELL_INFOS = frozenset({"", "sh", "bash", "console", "shell"})

_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")
_PROMPT = re.compile(r"^(?:[\w.-]*\$\s+)?(?:\.venv/bin/)?")
#: A token that names a subcommand (a bench, ``tags detect``, a scenario, a component), not a path.
_WORD = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class DocCommand:
    """One command line of a document: where it is, and its words."""

    where: str
    words: tuple[str, ...]


def shell_lines(markdown: str) -> list[tuple[int, str]]:
    """``(line_number, line)`` of every line inside a shell block, backslash continuations joined."""
    lines: list[tuple[int, str]] = []
    fence: str | None = None
    pending: tuple[int, str] | None = None
    for number, line in enumerate(markdown.splitlines(), start=1):
        m = _FENCE.match(line)
        if fence is None:
            if m:
                fence = m.group(2) if m.group(3) in SHELL_INFOS else "skip:" + m.group(2)
            continue
        if m and line.strip().startswith(fence.removeprefix("skip:")) and not m.group(3):
            fence, pending = None, None
            continue
        if fence.startswith("skip:"):
            continue
        if pending is not None:
            number, line = pending[0], pending[1] + " " + line.strip()
            pending = None
        if line.rstrip().endswith("\\"):
            pending = (number, line.rstrip()[:-1])
            continue
        lines.append((number, line))
    return lines


def commands_in(markdown: str, name: str) -> list[DocCommand]:
    """The ``shared-attention`` and ``make`` commands of a document called ``name``."""
    found = []
    for number, line in shell_lines(markdown):
        text = _PROMPT.sub("", line.strip(), count=1)
        if not text.startswith(("shared-attention", "make")):
            continue
        text = text.split(" #", 1)[0]
        try:
            words = tuple(shlex.split(text))
        except ValueError:  # an unbalanced quote in prose-like lines: keep the words before it
            words = tuple(text.split())
        if words and words[0] in ("shared-attention", "make"):
            found.append(DocCommand(f"{name}:{number}", words))
    return found


def help_form(words: tuple[str, ...]) -> tuple[str, ...]:
    """The check of one documented command: ``shared-attention CMD [SUB] --help`` or ``make -n TARGET...``."""
    if words[0] == "make":
        targets = tuple(w for w in words[1:] if not w.startswith("-") and "=" not in w)
        return ("make", "-n", *(targets or ("demo",)))
    if len(words) < 2:
        return ("shared-attention", "--help")
    head = words[1:2]
    if len(words) > 2 and _WORD.match(words[2]):
        head = words[1:3]
    return ("shared-attention", *head, "--help")


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def documented_commands() -> dict[tuple[str, ...], list[str]]:
    """Each distinct check, with the places that need it."""
    checks: dict[tuple[str, ...], list[str]] = {}
    for path in documents():
        for cmd in commands_in(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT))):
            checks.setdefault(help_form(cmd.words), []).append(cmd.where)
    return checks


SAMPLE = """
Text with `shared-attention inline` that is not a command.

```sh
$ shared-attention launch face_to_face --duration 20   # a comment
shared-attention bench geo \\
    --quick
make demo
ls runs/
```

```python
shared-attention not_a_shell_block
```

```
robot$ .venv/bin/shared-attention call geo mu 0.6
make guard GUARD_ARGS="--advisory geo"
```
"""


def test_commands_are_read_from_shell_blocks_only():
    cmds = commands_in(SAMPLE, "S.md")
    assert [c.words[:3] for c in cmds] == [
        ("shared-attention", "launch", "face_to_face"),
        ("shared-attention", "bench", "geo"),
        ("make", "demo"),
        ("shared-attention", "call", "geo"),
        ("make", "guard", "GUARD_ARGS=--advisory geo"),
    ]
    assert cmds[1].words == ("shared-attention", "bench", "geo", "--quick")
    assert cmds[0].where == "S.md:5"


def test_help_forms():
    assert help_form(("shared-attention", "launch", "face_to_face", "--duration", "20")) == (
        "shared-attention",
        "launch",
        "face_to_face",
        "--help",
    )
    assert help_form(("shared-attention", "play", "runs/<...>/session.rrd")) == ("shared-attention", "play", "--help")
    assert help_form(("shared-attention", "bench", "geo", "--quick")) == ("shared-attention", "bench", "geo", "--help")
    assert help_form(("make", "guard", "GUARD_ARGS=--advisory geo")) == ("make", "-n", "guard")


#: one process runs every ``shared-attention`` check in turn (each through the CLI's ``main``, its
#: output captured), so that the package is imported once rather than once per check
RUN_ALL = """
import contextlib, io, json, sys
from shared_attention.cli import main
results = []
for argv in json.loads(sys.stdin.read()):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except Exception as e:  # a crash of one check is that check's failure, not the others'
            code, err = 1, io.StringIO(f"{type(e).__name__}: {e}")
    results.append({"returncode": code or 0, "stderr": err.getvalue()})
print(json.dumps(results))
"""


def _run(check: tuple[str, ...]) -> subprocess.CompletedProcess:
    if check[0] == "make":
        return subprocess.run(check, cwd=ROOT, capture_output=True, text=True, timeout=60)
    return _cli_results()[check]


@functools.cache
def _cli_results() -> dict[tuple[str, ...], subprocess.CompletedProcess]:
    """Every ``shared-attention`` check's exit code and stderr, from one process."""
    checks = sorted(c for c in CHECKS if c[0] == "shared-attention")
    p = subprocess.run(
        [sys.executable, "-c", RUN_ALL],
        input=json.dumps([list(c[1:]) for c in checks]),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, f"the checks' process failed: {p.stderr[-800:]}"
    rows = json.loads(p.stdout.strip().splitlines()[-1])
    return {
        c: subprocess.CompletedProcess(c, r["returncode"], "", r["stderr"]) for c, r in zip(checks, rows, strict=True)
    }


CHECKS = documented_commands()


def test_the_docs_show_commands():
    assert any(c[0] == "make" for c in CHECKS) and any(c[0] == "shared-attention" for c in CHECKS)


@pytest.mark.system
@pytest.mark.parametrize("check", sorted(CHECKS), ids=" ".join)
def test_documented_command_runs(check: tuple[str, ...]):
    p = _run(check)
    assert p.returncode == 0, (
        f"{' '.join(check)} exited {p.returncode} (shown at {', '.join(CHECKS[check])}): {p.stderr.strip()[-500:]}"
    )


@pytest.mark.system
def test_knobs_page_is_the_table_of_the_code():
    from shared_attention.interfaces import knobs

    page = (ROOT / "docs" / "KNOBS.md").read_text(encoding="utf-8")
    for scope in knobs.SCOPES:
        assert knobs.markdown_table((scope,)) in page, (
            f"docs/KNOBS.md: the {scope} table differs from interfaces/knobs.py"
        )


def test_readme_is_short_and_lists_every_command_once():
    from shared_attention.cli import COMMANDS

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    assert readme.count("<!-- results:begin -->") == 1 and readme.count("<!-- results:end -->") == 1
    rows = [line for line in readme.splitlines() if line.startswith("| `")]
    listed = [re.match(r"\| `([a-z0-9_]+)", row).group(1) for row in rows if re.match(r"\| `[a-z0-9_]+[ `]", row)]
    for command in COMMANDS:
        assert listed.count(command) == 1, (
            f"README.md: the command table lists {command!r} {listed.count(command)} times"
        )
