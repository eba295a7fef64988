"""The project speaks about itself only: no work-log words, no first-person narration, no foreign paths.

Every tracked text file is scanned for references to how the code was made (numbered sessions, issues and
rounds), for first-person narration, and for absolute paths outside the repository. A hit fails the test with
``file:line: text`` so the line can be reworded to state the fact itself.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Suffixes never read as text (images, recordings, archives).
BINARY_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".gif", ".rrd", ".mcap", ".c3d", ".npz", ".npy", ".gz", ".zip"})

#: Work-log words (session, issue, round; singular or plural) followed by a number, after a space, a
#: "#" or a hyphen; a file counter such as ``session-0001.rrd`` (four digits after a hyphen) is a name.
_WORKLOG = re.compile(r"\b(?:sessions?|issues?|rounds?)(?:[ \t]*#?[ \t]*\d|-\d(?!\d{3}))", re.IGNORECASE)

#: First person singular as a word in prose ("I had", "I did", "I'm"); "I/O", "I-frame" and code such as
#: ``I = np.eye(3)`` or ``I[0]`` do not match, since a lowercase word (or an apostrophe) must follow.
_FIRST_PERSON = re.compile(r"(?<![\w/.\-'\"`])I(?:'(?:m|ve|d|ll)\b|[ \t]+[a-z]+\b)(?![/(\[=])")

#: Words after which a bare "I" is a name, not narration ("for I in", "matrix I is").
_FIRST_PERSON_ALLOWED_NEXT = frozenset({"in", "is", "of", "and", "or", "to", "as", "if", "for"})

#: Absolute paths that belong to a work machine, not to the project.
_FOREIGN_PATH = re.compile(r"(?:(?<![\w.])/(?:work|home|root)/|/tmp/sa[-]heavy|\.\./shared\b)")


def scan_text(text: str) -> list[tuple[int, str]]:
    """Return ``(line_number, line)`` for each line of ``text`` that speaks of how the project was made.

    Line numbers start at 1. A line is reported once even when several patterns match it.
    """
    hits: list[tuple[int, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if _WORKLOG.search(line) or _FOREIGN_PATH.search(line) or _first_person(line):
            hits.append((number, line.strip()))
    return hits


def _first_person(line: str) -> bool:
    """True when ``line`` holds "I" used as the narrator."""
    for match in _FIRST_PERSON.finditer(line):
        next_word = match.group(0)[1:].strip().lstrip("'")
        if next_word not in _FIRST_PERSON_ALLOWED_NEXT:
            return True
    return False


def tracked_text_files(root: Path) -> list[Path]:
    """Tracked files of the repository at ``root`` that decode as UTF-8 text."""
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True).stdout
    files = []
    for name in listed.decode().split("\0"):
        path = root / name
        if not name or path.suffix.lower() in BINARY_SUFFIXES or not path.is_file():
            continue
        try:
            path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        files.append(path)
    return files


def scan_tree(root: Path) -> list[str]:
    """``file:line: text`` for every hit in the tracked text files under ``root``."""
    report = []
    for path in tracked_text_files(root):
        for number, line in scan_text(path.read_text(encoding="utf-8")):
            report.append(f"{path.relative_to(root)}:{number}: {line}")
    return report


@pytest.mark.parametrize(
    "line",
    [
        "session " + "3",
        "sessions " + "8-16 moved the recorder",
        "as issue #" + "19 asked",
        "measured in round-" + "9",
        "Round " + "10: the chooser",
        "I " + "had to restart the router",
        "then I " + "did the sweep",
        "I'" + "m not sure",
        "data in /" + "work/shared/data",
        "see ../" + "shared/DESIGN.md",
        "the lock /tmp/" + "sa-heavy.lock",
        "cd /" + "home/user/repo",
    ],
)
def test_scanner_flags_history(line: str) -> None:
    text = "A clean first line.\n" + line + "\n"
    assert scan_text(text) == [(2, line)]


@pytest.mark.parametrize(
    "line",
    [
        "I/O stays in the shell",
        "I = np.eye(3)",
        "R = I[0:3, 0:3]",
        "for I in range(3):",
        "the Zenoh session opens once",
        "round(x, 3) rounds to millimetres",
        "rounds to 3 decimals",  # no digit right after the word
        "an issue with the clock",
        "reads /proc/self/stat and /dev/video0",
        "config under /etc/shared-attention/ or /usr/share/",
        "runs/face_to_face/rrd/seg-0001/",
        'assert names == ["session-0000.rrd", "session-0001.rrd"]',
        'router_config("unixsock-stream//tmp/sa-x.sock")',
    ],
)
def test_scanner_passes_clean_lines(line: str) -> None:
    assert scan_text(line) == []


def test_tree_speaks_only_about_itself() -> None:
    report = scan_tree(ROOT)
    assert not report, "lines that speak of how the project was made:\n" + "\n".join(report)
