"""A person's rerun cycle puts its stamp on the timeline at its first log call, and only then."""

from shared_attention.modules.geo.component import _TimedStream


class _Shell:
    def __init__(self):
        self.times, self.logged = [], []
        self.rr = self

    def log_time(self, stamp_ns):
        self.times.append(stamp_ns)

    def log(self, *args, **kwargs):
        self.logged.append((self.times[-1] if self.times else None, args, kwargs))


def test_no_log_call_sets_no_time():
    shell = _Shell()
    _TimedStream(shell, 5)
    assert shell.times == []


def test_the_first_log_call_sets_the_time_once():
    shell = _Shell()
    rec = _TimedStream(shell, 7)
    rec.log("a", 1)
    rec.log("b", 2, static=True)
    assert shell.times == [7]
    assert shell.logged == [(7, ("a", 1), {}), (7, ("b", 2), {"static": True})]
