"""The command line explains itself: every command's and bench's help, ``--json -``, one-line errors.

Each ``--help`` runs in this process with argparse's ``print_help`` watched, so that every parser
that printed its help is checked: each option has a help text, and the summary that
``shared-attention --help`` (or ``bench --help``) shows for the command is its parser's description.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest
from shared_attention.bench.cli import BENCHES

import shared_attention.cli as cli

ROOT = Path(__file__).resolve().parents[1]
C3D = ROOT.parent / "shared" / "data" / "c3d" / "mac_walk1.c3d"
#: commands with a level of tools below them: the tool's own help is checked too
TOOLS = {"tags": ["detect"], "mocap": ["c3d"], "component": ["head_ctrl", "attention_behaviour"]}


def flat(text: str) -> str:
    return " ".join(text.split())


def run_help(argv: list[str], capsys, monkeypatch) -> tuple[int, str, list[argparse.ArgumentParser]]:
    """``shared-attention ARGV --help`` in this process: exit status, stdout, the parsers that printed."""
    printed: list[argparse.ArgumentParser] = []
    original = argparse.ArgumentParser.print_help

    def watched(self, file=None):
        printed.append(self)
        return original(self, file)

    monkeypatch.setattr(argparse.ArgumentParser, "print_help", watched)
    try:
        code = cli.main([*argv, "--help"])
    except SystemExit as e:
        code = e.code or 0
    return code, capsys.readouterr().out, printed


def undocumented(parser: argparse.ArgumentParser) -> list[str]:
    """The options and arguments of ``parser`` without a help text (argparse's own -h aside)."""
    return [
        "/".join(a.option_strings) or a.dest
        for a in parser._actions
        if not isinstance(a, argparse._HelpAction) and a.help != argparse.SUPPRESS and not (a.help or "").strip()
    ]


def test_the_top_help_lists_every_command_with_its_summary(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    listed = [line.split()[0] for line in out.split("commands:\n")[1].split("\n\n")[0].splitlines()]
    assert listed == list(cli.COMMANDS)
    for name, (_, summary) in cli.COMMANDS.items():
        assert f"  {name}" in out and summary in out
    assert "``" not in out and ":func:" not in out


def test_version_is_the_package_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"shared-attention {version('shared-attention')}"


@pytest.mark.parametrize("command", list(cli.COMMANDS))
def test_every_command_help_exits_0_with_its_summary_and_every_option_explained(command, capsys, monkeypatch):
    code, out, parsers = run_help([command], capsys, monkeypatch)
    assert code == 0, out
    assert flat(cli.COMMANDS[command][1]) in flat(out)
    assert "python -m" not in out and "runtime.run" not in out
    for p in parsers:
        assert not undocumented(p), f"{p.prog}: options without help: {undocumented(p)}"
    for tool in TOOLS.get(command, []):
        code, out, parsers = run_help([command, tool], capsys, monkeypatch)
        assert code == 0 and parsers, out
        for p in parsers:
            assert not undocumented(p), f"{p.prog}: options without help: {undocumented(p)}"


@pytest.mark.system  # the simulator's and GEO's imports load EGL, which runs ldconfig
def test_every_component_help_exits_0_with_every_option_explained(capsys, monkeypatch):
    from shared_attention.runtime.registry import COMPONENTS

    for name in COMPONENTS:
        code, out, parsers = run_help(["component", name], capsys, monkeypatch)
        assert code == 0 and parsers and f"shared-attention component {name}" in out, out
        assert all(not undocumented(p) for p in parsers), (name, [undocumented(p) for p in parsers])


def test_bench_help_lists_every_bench_and_exits_0(capsys):
    assert cli.main(["bench", "--help"]) == 0
    out = capsys.readouterr().out
    for name, (_, summary) in BENCHES.items():
        assert f"  {name}" in out and summary in out
    assert "guard" not in BENCHES  # the regression guard is the command check


@pytest.mark.system  # the benches' imports load EGL, which runs ldconfig
@pytest.mark.parametrize("bench", list(BENCHES))
def test_every_bench_help_exits_0_with_its_summary_and_every_option_explained(bench, capsys, monkeypatch):
    code, out, parsers = run_help(["bench", bench], capsys, monkeypatch)
    assert code == 0, out
    assert flat(BENCHES[bench][1]) in flat(out)
    assert "--seconds" not in out
    assert parsers and all(not undocumented(p) for p in parsers), [undocumented(p) for p in parsers]


BAD = [
    ["no-such-command"],
    [],
    ["bench", "no_such_bench"],
    ["bench"],
    ["component", "no_such_component"],
    ["eval", "--seeds", "many"],
    ["eval", "--faults"],
    ["launch", "--duration", "-3"],
    ["faults", "laptop"],
    ["soak", "--duration", "0"],
    ["play", "no/such/run"],
    ["export", "no/such/session.rrd", "--mcap", "out.mcap"],
    ["export", "x.rrd", "--mcap", "out.mcap", "--images-every", "0"],
    ["merge", "no/such/run"],
    ["tags", "detect", "x.png", "--camera", "c.yaml"],
    ["mocap", "c3d", "x.c3d", "--markers", "A,B"],
    ["check", "--tries", "0"],
    ["bench", "placement", "--modes", "nonsense"],
    ["bench", "two_hosts", "--variants", "nonsense"],
]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a) or "(nothing)")
def test_a_bad_argument_is_one_line_on_stderr_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], err


def shared_attention(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "shared_attention.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
        env=dict(os.environ, **(env or {})),
    )


@pytest.mark.system
def test_a_bad_argument_in_a_real_process_is_one_line_and_exit_2():
    r = shared_attention("eval", "--persons", "9")
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.strip().splitlines()) == 1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.system
def test_ps_json_to_stdout_is_valid_json_even_with_no_router():
    r = shared_attention("ps", "--json", "-", env={"SA_ROUTER": f"tcp/127.0.0.1:{free_port()}"})
    assert r.returncode == 1 and json.loads(r.stdout) == []
    assert "error" in r.stderr


def test_tags_detect_json_to_stdout_and_to_a_file(tmp_path, capsys):
    import cv2

    image = tmp_path / "blank.png"
    cv2.imwrite(str(image), np.full((120, 160), 200, np.uint8))
    assert cli.main(["tags", "detect", str(image), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out) == [{"image": str(image), "detections": []}]
    out = tmp_path / "sub" / "tags.json"
    assert cli.main(["tags", "detect", str(image), "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == [{"image": str(image), "detections": []}]
    assert "0 tag(s)" in capsys.readouterr().out


@pytest.mark.skipif(not C3D.exists(), reason="the shared data's C3D recordings are absent")
def test_mocap_c3d_json_to_stdout(capsys):
    assert cli.main(["mocap", "c3d", str(C3D), "--markers", "THEA,FHEA,RHEA", "--json", "-"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["frames"] and doc["file"] == str(C3D)
    assert "frames" in err  # the summary line goes to stderr, out of the JSON's way


@pytest.mark.system  # viman's renders load EGL, which runs ldconfig
@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "mocap", "--duration", "0.3"],
        ["bench", "viman", "throughput", "--duration", "0.3"],
        ["bench", "ros2", "--repeat", "3"],
    ],
    ids=lambda a: a[1],
)
def test_bench_json_to_stdout_is_one_json_document(argv, capsys):
    assert cli.main([*argv, "--json", "-"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows


@pytest.mark.system  # the benches' imports load EGL, which runs ldconfig
def test_every_json_option_means_a_file_or_stdout(capsys, monkeypatch):
    """No ``--json`` is a bare flag or takes an optional value any more: each takes FILE."""
    for command in cli.COMMANDS:
        argvs = [[command]] + [[command, t] for t in TOOLS.get(command, [])]
        argvs += [["bench", b] for b in BENCHES] if command == "bench" else []
        for argv in argvs:
            _, _, parsers = run_help(argv, capsys, monkeypatch)
            for p in parsers:
                for a in p._actions:
                    if "--json" in a.option_strings:
                        assert a.nargs is None and a.metavar == "FILE" and a.type is None, p.prog
