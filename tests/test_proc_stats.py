"""runtime/proc_stats.py: the /proc parsers on fixture text, a reading of a fake /proc, the arithmetic
of a process's usage and of a launch's bill."""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_attention.runtime.proc_stats import (
    TICKS_PER_S,
    LaunchSample,
    ProcSample,
    ThreadSample,
    bill,
    parse_pss_kb,
    parse_stat,
    parse_voluntary_switches,
    sample,
    usage,
)

STATUS = """Name:\tpython3
State:\tS (sleeping)
Pid:\t4242
Threads:\t9
voluntary_ctxt_switches:\t1234
nonvoluntary_ctxt_switches:\t56
"""

ROLLUP = """55d0c0de0000-7ffd00000000 ---p 00000000 00:00 0                          [rollup]
Rss:              201340 kB
Pss:              150123 kB
Pss_Dirty:         90000 kB
Shared_Clean:      80000 kB
"""


def _stat(pid: int, comm: str, ticks: int, child_ticks: int = 0, ppid: int = 1) -> str:
    # after "(comm)": state ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime stime cutime cstime
    f = ["S", str(ppid), "0", "0", "0", "0", "0", "0", "0", "0", "0", str(ticks), "0", str(child_ticks), "0"]
    return f"{pid} ({comm}) " + " ".join(f + ["20", "0"] + ["0"] * 30)


def test_parse_stat_reads_a_comm_with_spaces_and_parentheses():
    assert parse_stat(_stat(7, "task-assess (x) y", 42, 9, ppid=3)) == ("task-assess (x) y", 42, 9, 3)


def test_parse_status_and_rollup():
    assert parse_voluntary_switches(STATUS) == 1234
    assert parse_pss_kb(ROLLUP) == 150123
    with pytest.raises(ValueError):
        parse_voluntary_switches("Name:\tx\n")
    with pytest.raises(ValueError):
        parse_pss_kb("Rss: 1 kB\n")


def _fake_proc(root: Path, pid: int, ticks: int, threads: dict[int, tuple[str, int, int]], pss_kb: int) -> None:
    d = root / str(pid)
    (d / "task").mkdir(parents=True)
    (d / "stat").write_text(_stat(pid, "python3", ticks, child_ticks=5))
    (d / "smaps_rollup").write_text(ROLLUP.replace("150123", str(pss_kb)))
    for tid, (name, t_ticks, switches) in threads.items():
        (d / "task" / str(tid)).mkdir()
        (d / "task" / str(tid) / "stat").write_text(_stat(tid, name, t_ticks))
        (d / "task" / str(tid) / "status").write_text(STATUS.replace("1234", str(switches)))


def test_sample_reads_every_thread_of_a_fake_proc(tmp_path):
    _fake_proc(tmp_path, 10, 300, {10: ("python3", 100, 7), 11: ("rx-0", 200, 900)}, 2048)
    s = sample(10, tmp_path)
    assert s == ProcSample(10, 300, 5, {10: ThreadSample("python3", 100, 7), 11: ThreadSample("rx-0", 200, 900)}, 2048)
    assert sample(11, tmp_path) is None  # gone
    assert sample(10, tmp_path, pss=False).pss_kb is None


def test_usage_sums_the_threads_wakeups_and_counts_a_new_thread_whole():
    t = TICKS_PER_S
    before = ProcSample(10, 0, 0, {10: ThreadSample("main", 0, 100), 11: ThreadSample("rx-0", 0, 1000)}, 1000)
    after = ProcSample(
        10,
        t,  # one second of processor time in a 2 s window: half a core
        0,
        {
            10: ThreadSample("main", t // 2, 110),
            11: ThreadSample("rx-0", t // 2, 1190),
            12: ThreadSample("rx-0", 0, 10),  # started within the window
        },
        1_000_000,
    )
    u = usage(before, after, 2.0)
    assert u.cpu_pct == pytest.approx(50.0)
    assert u.wakeups_per_s == pytest.approx((10 + 190 + 10) / 2.0)
    assert u.pss_mb == pytest.approx(1_000_000 * 1024 / 1e6)
    assert u.threads["rx-0"] == pytest.approx((25.0, 100.0))
    with pytest.raises(ValueError):
        usage(before, ProcSample(99, 0), 2.0)
    with pytest.raises(ValueError):
        usage(before, after, 0.0)


def _proc(pid: int, cpu_s: float, child_s: float = 0.0, pss_mb: float = 100.0, switches: int = 0) -> ProcSample:
    return ProcSample(
        pid,
        round(cpu_s * TICKS_PER_S),
        round(child_s * TICKS_PER_S),
        {pid: ThreadSample("main", round(cpu_s * TICKS_PER_S), switches)},
        round(pss_mb * 1e6 / 1024),
    )


def test_bill_totals_the_product_without_sim_with_the_launcher_and_merges_spares_apart():
    before = LaunchSample(
        0.0,
        {
            "launcher": _proc(1, 0.0),
            "sim": _proc(2, 0.0),
            "geo": _proc(3, 0.0),
            "geo*": _proc(4, 0.0),
            "sim*": _proc(5, 0.0),
            "viman": _proc(6, 0.0),
        },
        {"geo": {"in": {"head_pose": 0, "objects": 0}, "out": {"attention": 0}}},
    )
    after = LaunchSample(
        10.0,
        {
            "launcher": _proc(1, 0.5, child_s=0.2, pss_mb=50.0, switches=300),  # 5 % + 2 % of merges
            "sim": _proc(2, 4.0),  # outside the product
            "geo": _proc(3, 2.0, pss_mb=200.0, switches=1000),  # 20 %
            "geo*": _proc(4, 0.1, pss_mb=90.0),  # 1 %
            "sim*": _proc(5, 0.1, pss_mb=90.0),  # outside the product
            "viman": _proc(60, 3.0),  # restarted within the window: left out
        },
        {"geo": {"in": {"head_pose": 1000, "objects": 0}, "out": {"attention": 300}}},
    )
    b = bill(before, after)
    assert b["product_cpu_pct"] == pytest.approx(5.0 + 2.0 + 20.0)  # the spares' apart
    assert b["spares_cpu_pct"] == pytest.approx(1.0)
    assert b["merge_cpu_pct"] == pytest.approx(2.0)
    assert b["product_pss_mb"] == pytest.approx(50.0 + 200.0 + 90.0, abs=0.1)
    assert b["cpu_pct"] == {"launcher": 5.0, "sim": 40.0, "geo": 20.0}
    assert b["spares"]["geo"]["cpu_pct"] == 1.0 and "sim" in b["spares"]
    assert b["wakeups_per_s"]["geo"] == 100.0 and b["wakeups_per_s"]["launcher"] == 30.0
    assert b["msgs_per_s"]["geo"] == {"in/head_pose": 100.0, "in/objects": 0.0, "out/attention": 30.0}
    assert b["cpu_us_per_msg"]["geo"] == {"head_pose": 2000.0}  # 2 s of processor over 1000 messages
    assert b["threads"]["geo"] == {"main": [20.0, 100.0]}


def test_bill_refuses_a_window_that_does_not_go_forward():
    s = LaunchSample(5.0, {})
    with pytest.raises(ValueError):
        bill(s, s)
