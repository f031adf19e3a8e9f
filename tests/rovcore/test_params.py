"""The registry, .param files and the PARAM protocol served over a link."""

import math

import pytest

from rovcore.params import (
    ParamDef,
    ParamError,
    ParamRegistry,
    load_definitions,
    read_param_file,
)
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.param_server import ParamServer
from rovlink.protocol import mavlink

DEFS = [
    ParamDef("DEC_PITCH_KP", 2.0, 0.0, 50.0, "1/s", "pitch-rate P gain", "dec"),
    ParamDef("FS_GCS_TIMEOUT", 2.0, 0.5, 30.0, "s", "GCS heartbeat timeout", "failsafe"),
]


def test_packaged_definitions_are_valid():
    defs = load_definitions()
    assert defs and all(len(d.name) <= 16 and d.description for d in defs)
    reg = ParamRegistry()
    assert reg["SYSID_THISMAV"] == 1


def test_set_checks_range_and_finiteness_and_keeps_old_value():
    reg = ParamRegistry(DEFS)
    assert reg.set("DEC_PITCH_KP", 3.5) == 3.5
    for bad in (-1.0, 51.0, math.nan, math.inf, "abc"):
        with pytest.raises(ParamError):
            reg.set("DEC_PITCH_KP", bad)
        assert reg["DEC_PITCH_KP"] == 3.5
    with pytest.raises(ParamError, match="no parameter"):
        reg.set("NOPE", 1)
    assert reg.group("failsafe") == {"FS_GCS_TIMEOUT": 2.0}


def test_listeners_hear_every_accepted_change_and_no_refused_one(tmp_path):
    reg = ParamRegistry(DEFS)
    heard = []
    reg.listeners.append(lambda name, value: heard.append((name, value, reg[name])))
    reg.set("DEC_PITCH_KP", 3)
    with pytest.raises(ParamError):
        reg.set("DEC_PITCH_KP", 99.0)
    path = tmp_path / "a.param"
    path.write_text("FS_GCS_TIMEOUT 4.5\nDEC_PITCH_KP 1e9\n")
    assert len(reg.load(path)) == 1
    assert heard == [("DEC_PITCH_KP", 3.0, 3.0), ("FS_GCS_TIMEOUT", 4.5, 4.5)]
    assert type(heard[0][1]) is float  # the value as the registry holds it


def test_bad_definitions_are_refused(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('[g.A_NAME_THAT_IS_TOO_LONG]\ndefault=1\nmin=0\nmax=2\nunit=""\ndescription="x"\n')
    with pytest.raises(ParamError, match="longer than 16"):
        load_definitions(f)
    f.write_text('[g.X]\ndefault=5\nmin=0\nmax=2\nunit=""\ndescription="x"\n')
    with pytest.raises(ParamError, match="out of range"):
        load_definitions(f)
    f.write_text('[g.X]\ndefault=1\n')
    with pytest.raises(ParamError, match="lacks"):
        load_definitions(f)


def test_param_file_round_trip_and_foreign_formats(tmp_path):
    reg = ParamRegistry(DEFS)
    reg.set("FS_GCS_TIMEOUT", 5.25)
    path = tmp_path / "a.param"
    reg.save(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "# rov-params-format 2" and lines[2].split() == ["FS_GCS_TIMEOUT", "5.25"]
    fresh = ParamRegistry(DEFS)
    assert fresh.load(path) == [] and fresh["FS_GCS_TIMEOUT"] == 5.25

    mixed = tmp_path / "mixed.param"
    mixed.write_text("# QGC, Mission Planner and MAVProxy forms\n"
                     "1\t1\tDEC_PITCH_KP\t4.5\t9\n"
                     "FS_GCS_TIMEOUT,7\n"
                     "DEC_PITCH_KP 99   # out of range\n"
                     "garbage line here\n"
                     "FS_GCS_TIMEOUT abc\n")
    problems = fresh.load(mixed)
    assert (fresh["DEC_PITCH_KP"], fresh["FS_GCS_TIMEOUT"]) == (4.5, 7.0)
    assert [p.split(":")[1] for p in problems] == ["4", "5", "6"], problems
    assert list(read_param_file(mixed, [])) [0] == (2, "DEC_PITCH_KP", 4.5)


@pytest.fixture
def served():
    a, b = MemoryTransport.pair()
    reg = ParamRegistry(DEFS)
    server = ParamServer(reg, Endpoint(a, 1, 1))
    gcs = Endpoint(b, 255, 190)

    def exchange(msg):
        gcs.send(msg)
        for m in server.endpoint.recv():
            server.handle(m)
        return gcs.recv()

    return reg, server, gcs, exchange


def test_request_list_and_read(served):
    reg, server, gcs, exchange = served
    values = exchange(gcs.mav.param_request_list_encode(1, 1))
    assert [(v.param_id, v.param_index, v.param_count) for v in values] == [
        ("DEC_PITCH_KP", 0, 2), ("FS_GCS_TIMEOUT", 1, 2)]
    (v,) = exchange(gcs.mav.param_request_read_encode(1, 1, b"FS_GCS_TIMEOUT", -1))
    assert (v.param_id, v.param_value) == ("FS_GCS_TIMEOUT", 2.0)
    (v,) = exchange(gcs.mav.param_request_read_encode(1, 1, b"", 0))
    assert v.param_id == "DEC_PITCH_KP"
    assert exchange(gcs.mav.param_request_list_encode(9, 1)) == []  # another vehicle's


def test_set_good_and_bad_values(served):
    reg, server, gcs, exchange = served
    (v,) = exchange(gcs.mav.param_set_encode(1, 1, b"DEC_PITCH_KP", 7.5,
                                             mavlink.MAV_PARAM_TYPE_REAL32))
    assert v.param_value == 7.5 and reg["DEC_PITCH_KP"] == 7.5
    text, v = exchange(gcs.mav.param_set_encode(1, 1, b"DEC_PITCH_KP", 1e6,
                                                mavlink.MAV_PARAM_TYPE_REAL32))
    assert text.get_type() == "STATUSTEXT" and "out of range" in text.text
    assert v.param_value == 7.5 and reg["DEC_PITCH_KP"] == 7.5 and server.refused == 1
    text, v = exchange(gcs.mav.param_set_encode(1, 1, b"DEC_PITCH_KP", math.nan,
                                                mavlink.MAV_PARAM_TYPE_REAL32))
    assert "not finite" in text.text and reg["DEC_PITCH_KP"] == 7.5
    (text,) = exchange(gcs.mav.param_set_encode(1, 1, b"NO_SUCH", 1.0,
                                                mavlink.MAV_PARAM_TYPE_REAL32))
    assert "no parameter" in text.text


def test_a_parameter_with_listed_values_takes_only_those(tmp_path):
    """MOTn_DIRECTION is -1 or 1: a 0 (a motor silently disabled) or 0.5 within [min, max]
    is refused like a value out of range, and the old value stays."""
    reg = ParamRegistry()
    assert reg.defs["MOT4_DIRECTION"].values == {-1.0: "reversed", 1.0: "normal"}
    assert reg.set("MOT4_DIRECTION", -1) == -1.0
    for bad in (0.0, 0.5, -0.999):
        with pytest.raises(ParamError, match="not one of -1 reversed, 1 normal"):
            reg.set("MOT4_DIRECTION", bad)
        assert reg["MOT4_DIRECTION"] == -1.0
    f = tmp_path / "p.toml"
    f.write_text('[g.X]\ndefault=0\nmin=-1\nmax=1\nvalues={ "-1" = "a", "1" = "b" }\nunit=""\n'
                 'description="x"\n')
    with pytest.raises(ParamError, match="not one of"):
        load_definitions(f)  # a default that is not one of its values


def test_a_set_of_allowed_values_refuses_the_others_with_their_reason():
    d = ParamDef("MODE_X", 0.0, 0.0, 9.0, "", "a choice", integer=True,
                 values={0.0: "off", 1.0: "slow", 3.0: "fast"},
                 refusals={2.0: "medium was removed"})
    assert d.check(3) == 3.0
    with pytest.raises(ParamError, match=r"^MODE_X=2: medium was removed$"):
        d.check(2)
    with pytest.raises(ParamError, match=r"^MODE_X=4 is not one of 0 off, 1 slow, 3 fast$"):
        d.check(4)
    with pytest.raises(ParamError, match="out of range"):  # the range is checked first
        d.check(10)
    reg = ParamRegistry([d])
    with pytest.raises(ParamError):
        reg.set("MODE_X", 4)
    assert reg["MODE_X"] == 0.0


def test_allowed_values_can_be_declared_in_toml(tmp_path):
    f = tmp_path / "p.toml"
    table = '[g.CTL]\ndefault=1\nmin=0\nmax=5\nunit=""\ndescription="x"\ninteger=true\n'
    f.write_text(table + 'values = { 0 = "PID", 1 = "LQ" }\n')
    (d,) = load_definitions(f)
    assert d.values == {0.0: "PID", 1.0: "LQ"}
    with pytest.raises(ParamError, match="CTL=4 is not one of 0 PID, 1 LQ"):
        d.check(4)
    f.write_text(table.replace("default=1", "default=3") + 'values = { 0 = "PID", 1 = "LQ" }\n')
    with pytest.raises(ParamError, match="CTL=3 is not one of"):  # a default it refuses
        load_definitions(f)
    f.write_text(table + 'values = ["PID", "LQ"]\n')
    with pytest.raises(ParamError, match="write values as"):
        load_definitions(f)
