"""The contract's argument vocabulary (interfaces/declaration.py), without Zenoh: types, ranges,
finite values, named bounds, unknown arguments, declarations checked against their code."""

from __future__ import annotations

import argparse
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_attention.interfaces.components import ALL_COMPONENTS, GEO, HEAD_CTRL, SIM
from shared_attention.interfaces.declaration import (
    Arg,
    ArgError,
    Bool,
    Component,
    Float,
    Int,
    ListOf,
    OneOf,
    Record,
    Service,
    Str,
    Task,
    UnresolvedBound,
    Vec,
    attribute,
    check_value,
    validate_args,
)
from shared_attention.runtime.component import ComponentShell, ContractError
from shared_attention.runtime.params import add_params
from shared_attention.runtime.registry import COMPONENTS, shell_class

LOOK_AT = HEAD_CTRL.service("look_at")


def _refused(service: Service, args: dict, bounds=None) -> ArgError:
    with pytest.raises(ArgError) as e:
        validate_args(service, args, bounds)
    return e.value


def test_look_at_refuses_nan_short_and_bool_arguments_and_names_them():
    for point, reason in (
        ([math.nan, 0, 0], "element 0 (x) is not finite"),
        ([1, 2], "has 2 elements, not 3"),
        ([1, math.inf, 0], "element 1 (y) is not finite"),
        ("here", "is a string"),
        ([1, True, 0], "element 1 (y) is a bool"),
        (None, "is required"),
    ):
        e = _refused(LOOK_AT, {"point": point})
        assert e.arg == "point" and reason in str(e), str(e)
        assert "[x, y, z]" in str(e) and "\n" not in str(e)
    e = _refused(LOOK_AT, {"point": [1, 0, 1], "tolerance_deg": True})
    assert e.arg == "tolerance_deg" and "is a bool, not a number" in str(e)
    assert str(e).startswith("tolerance_deg=true: ")
    e = _refused(LOOK_AT, {"point": [1, 0, 1], "tolerance_deg": 90})
    assert "is above 45" in str(e)
    e = _refused(LOOK_AT, {"point": [1, 0, 1], "tolerence_deg": 1})
    assert e.arg == "tolerence_deg" and "unknown argument" in str(e) and "tolerance_deg" in str(e)


def test_clean_values_with_defaults_filled():
    got = validate_args(LOOK_AT, {"point": [1, 0, 1]})
    assert got == {"point": (1.0, 0.0, 1.0), "tolerance_deg": None, "timeout_s": 10.0}
    assert all(type(x) is float for x in got["point"])
    assert validate_args(LOOK_AT, {"point": (1, 0, 1), "tolerance_deg": 2})["tolerance_deg"] == 2.0
    assert type(validate_args(LOOK_AT, {"point": [1, 0, 1], "timeout_s": 3})["timeout_s"]) is float


def test_attribute_reads_with_no_value_and_sets_with_one():
    mu = GEO.service("mu")
    assert validate_args(mu, {}) == {"value": None}
    assert validate_args(mu, {"value": None}) == {"value": None}
    assert validate_args(mu, {"value": 1}) == {"value": 1.0}
    for bad, reason in (
        (0, "at or below 0"),
        (1.5, "above 1"),
        (True, "bool"),
        ("0.5", "string"),
        (math.nan, "not finite"),
    ):
        assert reason in str(_refused(mu, {"value": bad}))


def test_named_bound_is_data_resolved_by_the_component():
    cone = GEO.service("cone_deg")
    assert GEO.named_bounds() == {"fov_deg"}
    assert validate_args(cone, {"value": 80}, {"fov_deg": 90.0}) == {"value": 80.0}
    e = _refused(cone, {"value": 100}, {"fov_deg": 90.0})
    assert "above fov_deg = 90" in str(e)
    with pytest.raises(UnresolvedBound):
        validate_args(cone, {"value": 80}, {})
    assert "float in (0, fov_deg] deg" in str(cone.args[0].type)


def test_strings_lists_choices_records():
    see = GEO.service("what_does_agent_see")
    e = _refused(see, {"agent": [1]})
    assert e.arg == "agent" and "is a list, not a string" in str(e)
    assert "unhashable" not in str(e)
    assert _refused(see, {"agent": ""}).reason == "is empty"
    fixed = GEO.service("fixed_obstacles")
    assert validate_args(fixed, {"value": ["table"]}) == {"value": ("table",)}
    e = _refused(fixed, {"value": ["table", 3]})
    assert e.arg == "value[1]"
    det = ALL_COMPONENTS["viman"].service("detector")
    assert "is not one of" in str(_refused(det, {"family": "tag99"}))
    assert "is an integer, not true or false" in str(_refused(det, {"refine_edges": 1}))
    lim = HEAD_CTRL.service("limits")
    assert validate_args(lim, {"value": {"pan_deg": [-30, 30]}}) == {"value": {"pan_deg": (-30.0, 30.0)}}
    assert _refused(lim, {"value": {"pan_deg": [30, -30]}}).arg == "value.pan_deg"
    assert "not increasing" in str(_refused(lim, {"value": {"pan_deg": [30, -30]}}))
    assert _refused(lim, {"value": {"speed": 1}}).arg == "value.speed"
    assert "at or below 0" in str(_refused(lim, {"value": {"velocity_rad_s": 0}}))


def test_int_refuses_fractions_and_bools():
    count = Service("c", "function", (Arg("n", Int(ge=0)),))
    assert validate_args(count, {"n": 3}) == {"n": 3}
    assert "not an integer" in str(_refused(count, {"n": 2.5}))
    assert "bool" in str(_refused(count, {"n": False}))
    assert "below 0" in str(_refused(count, {"n": -1}))
    assert "is too large" in str(_refused(GEO.service("mu"), {"value": 10**400}))


def test_declarations_check_themselves():
    with pytest.raises(ArgError):
        Arg("x", Float(gt=0), -1.0)  # a default that breaks its own rule
    with pytest.raises(ValueError, match="optional"):
        Service("a", "attribute", (Arg("value", Float()),))
    with pytest.raises(TypeError, match="Arg"):
        Service("a", "function", {"x": "float"})  # the old prose form
    assert check_value(Arg("w", Int(ge=16), 320), 64) == 64
    with pytest.raises(ArgError):
        check_value(Arg("w", Int(ge=16), 320), 8)


def test_describe_prints_types_ranges_defaults_and_params():
    text = GEO.describe({"fov_deg": 120.0})
    assert "attribute mu: float in (0, 1]" in text
    assert "attribute cone_deg: float in (0, fov_deg] deg" in text
    assert "function  what_does_agent_see(agent: str) -> Visibility" in text
    assert "param --dwell-s float in [0, 60] s = 0.4" in text
    assert "bound fov_deg = 120" in text
    assert (
        "look_at(point: [x, y, z] m (world), tolerance_deg: float in (0, 45] deg (optional), "
        "timeout_s: float in (0, 600] s = 10.0)" in HEAD_CTRL.describe()
    )
    assert "duration_s: float in [0, 3600] s" in SIM.describe()
    for c in ALL_COMPONENTS.values():  # every argument of every service is typed data
        for s in c.services:
            assert all(isinstance(a, Arg) for a in s.args)


def test_params_become_checked_command_line_options(capsys):
    p = argparse.ArgumentParser()
    add_params(p, GEO.params)
    a = p.parse_args(["--mu", "0.7", "--method", "naive", "--cone-deg", "500"])
    assert (a.mu, a.method, a.dwell_s, a.width, a.cone_deg) == (0.7, "naive", 0.4, 320, 500.0)
    for bad, said in (
        (["--mu", "1.5"], "argument --mu: 1.5 is above 1 (wants float in (0, 1])"),
        (["--mu", "nan"], "nan is not finite"),
        (["--width", "2.5"], "'2.5' is not int"),
        (["--method", "slow"], "invalid choice: 'slow'"),
    ):
        with pytest.raises(SystemExit):
            p.parse_args(bad)
        assert said in capsys.readouterr().err
    q = argparse.ArgumentParser()
    add_params(q, (Arg("flag", Bool(), False), Arg("at", Vec(names=("pan", "tilt")), None)))
    assert q.parse_args(["--flag", "--at", "1", "2"]).at == [1.0, 2.0]
    assert q.parse_args([]).flag is False


TOY = Component(
    name="toy",
    doc="a contract whose code misses parts",
    services=(
        Service("ping", "function", (Arg("n", Int()),)),
        Service("walk", "activity"),
        attribute("gain", Float(gt=0, le="max_gain")),
    ),
    tasks=(Task("loop", 0.1),),
    params=(Arg("start_gain", Float(gt=0, le="max_gain"), 1.0),),
)


class _Toy(ComponentShell):
    declaration = TOY

    def __init__(self, bounds=None):  # no Zenoh: check_contract needs only the class and args
        self.args = argparse.Namespace()
        self._bounds = bounds or {}

    def resolve_bounds(self):
        return self._bounds


def test_check_contract_names_every_missing_piece():
    with pytest.raises(ContractError) as e:
        _Toy().check_contract()
    msg = str(e.value)
    assert msg.startswith("component toy (_Toy): ")
    assert "function 'ping' has no srv_ping()" in msg and "activity 'walk' has no act_walk()" in msg
    assert "attribute 'gain' has no srv_gain()" in msg and "task 'loop' has no task_loop()" in msg

    class WrongArgs(_Toy):
        def srv_ping(self, count): ...
        def act_walk(self, activity): ...
        def srv_gain(self, value): ...
        def task_loop(self): ...

    with pytest.raises(ContractError, match=r"srv_ping\(\) does not take the declared arguments"):
        WrongArgs().check_contract()

    class Complete(WrongArgs):
        def srv_ping(self, n): ...

    with pytest.raises(ContractError, match=r"resolve_bounds\(\) gives no value for \['max_gain'\]"):
        Complete().check_contract()
    with pytest.raises(ContractError, match=r"parameter --start-gain 1.0: is above max_gain = 0.5"):
        Complete({"max_gain": 0.5}).check_contract()
    toy = Complete({"max_gain": 2.0})
    toy.check_contract()
    assert toy.args.start_gain == 1.0 and toy.bounds == {"max_gain": 2.0}  # the default, filled in


@pytest.mark.parametrize("name", sorted(COMPONENTS))
def test_every_component_has_code_for_its_whole_contract(name):
    shell_class(name).check_code()


def test_choice_and_str_render():
    assert str(OneOf(("a", "b"))) == "a|b"
    assert str(ListOf(Str())) == "[str, ...]"
    assert str(Record((Arg("k", Float(ge=0), None),))) == "{k?: float >= 0}"


# --- any JSON a caller can send: a clean value or an ArgError, never anything else ----------------

JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)
ALL_SERVICES = [(c, s) for c in ALL_COMPONENTS.values() for s in c.services]
BOUNDS = {"fov_deg": 120.0}


def _finite_leaves(x) -> bool:
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, tuple | list):
        return all(_finite_leaves(v) for v in x)
    if isinstance(x, dict):
        return all(_finite_leaves(v) for v in x.values())
    return True


@settings(max_examples=300, deadline=None)
@given(
    idx=st.integers(0, len(ALL_SERVICES) - 1),
    args=st.dictionaries(
        st.sampled_from(["value", "point", "agent", "tolerance_deg", "duration_s", "x"]), JSON, max_size=3
    ),
)
def test_any_json_gives_clean_values_or_an_arg_error(idx, args):
    component, service = ALL_SERVICES[idx]
    try:
        clean = validate_args(service, args, BOUNDS)
    except ArgError as e:
        assert e.arg and "\n" not in str(e)
        return
    assert set(clean) == {a.name for a in service.args}
    assert _finite_leaves(clean)
    for a in service.args:  # a bool only where a Bool is declared
        if isinstance(a.type, Float | Int | Vec):
            assert not isinstance(clean[a.name], bool)
