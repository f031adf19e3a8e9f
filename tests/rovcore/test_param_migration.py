"""Reading .param files of an older format (rovcore.param_migration): every old name and value
keeps its meaning, with a note; today's files are read as they are; stock tools' files too."""

from __future__ import annotations

import socket

import pytest

from autopilot.cli import main
from autopilot.persistence import save_changed_params
from rovcore import param_migration
from rovcore.param_migration import CHANGES, FORMAT2_ONLY, FORMAT_LINE, MEANINGS, renamed
from rovcore.params import ParamError, ParamRegistry

#: (old name, old value) → what today's parameters must say, written out by hand from the
#: format-1 descriptions: FS_GCS_ENABLE 1 surfaced, FS_LEAK_ACTION 1 surfaced, and so on.
EXPECTED = {
    ("FS_GCS_ENABLE", 0): {"FS_GCS_ENABLE": 0},
    ("FS_GCS_ENABLE", 1): {"FS_GCS_ENABLE": 4},
    ("FS_PILOT_ENABLE", 0): {"FS_PILOT_INPUT": 0},
    ("FS_PILOT_ENABLE", 1): {"FS_PILOT_INPUT": 1},
    ("FS_LEAK_ENABLE", 0): {"FS_LEAK_ENABLE": 0},
    ("FS_LEAK_ENABLE", 1): {"FS_LEAK_ENABLE": 2},  # with FS_LEAK_ACTION's default, 1: surface
    ("FS_LEAK_ACTION", 0): {"FS_LEAK_ENABLE": 1},
    ("FS_LEAK_ACTION", 1): {"FS_LEAK_ENABLE": 2},
    ("FS_BATT_ENABLE", 0): {"BATT_LOW_VOLT": 0.0, "BATT_CRT_VOLT": 0.0},
    ("FS_BATT_ENABLE", 1): {},
    ("FS_BATT_LOW_V", 22.5): {"BATT_LOW_VOLT": 22.5},
    ("FS_BATT_CRIT_V", 20.5): {"BATT_CRT_VOLT": 20.5},
    ("FS_BATT_ACTION", 0): {"BATT_FS_CRT_ACT": 0},
    ("FS_BATT_ACTION", 1): {"BATT_FS_CRT_ACT": 3},
    ("FS_EKF_ENABLE", 0): {"FS_EKF_ACTION": 0},
    ("FS_EKF_ENABLE", 1): {"FS_EKF_ACTION": 3},
    ("MAN_GAIN", 0.7): {"JS_GAIN_DEFAULT": 0.7},  # full stick: 70 % of full thrust, as before
    ("MAN_GAIN", 0.15): {"JS_GAIN_DEFAULT": 0.15, "JS_GAIN_MIN": 0.15},  # below ArduSub's min
}


def _load(tmp_path, text: str, name: str = "old.param") -> tuple[ParamRegistry, list, list]:
    path = tmp_path / name
    path.write_text(text)
    reg, notes = ParamRegistry(), []
    problems = reg.load(path, notes)
    return reg, problems, notes


def test_the_expectations_cover_every_old_name_and_value():
    """A Change added to the table without its expected reading here fails this test."""
    covered = {}
    for name, value in EXPECTED:
        covered.setdefault(name, set()).add(value)
    assert set(covered) == set(CHANGES)
    for name, change in CHANGES.items():
        if change.was is not None:
            assert covered[name] == set(change.was), name


@pytest.mark.parametrize("old, value", list(EXPECTED), ids=[f"{n}={v:g}" for n, v in EXPECTED])
def test_every_old_name_and_value_keeps_its_meaning(tmp_path, old, value):
    """A format-1 file (no version line) with the one value: today's parameters say what it
    said, everything else stays at its default, and one note names the old and the new (none
    where name and value stay the same: FS_GCS_ENABLE 0 is off in both formats)."""
    reg, problems, notes = _load(tmp_path, f"# saved by an older rov\n{old} {value:g}\n")
    assert problems == []
    defaults = ParamRegistry()
    changed = {n: v for n, v in reg.values.items() if v != defaults[n]}
    wanted = EXPECTED[(old, value)]
    assert changed == {n: v for n, v in wanted.items() if v != defaults[n]}
    assert all(reg[n] == v for n, v in wanted.items())
    if wanted == {old: value}:
        assert notes == []
        return
    assert len(notes) == 1 and notes[0].startswith(f"{tmp_path / 'old.param'}:2: {old} {value:g} ")
    assert "(format 1: " in notes[0] or CHANGES[old].was is None  # a voltage says "22.5 V"
    assert all(n in notes[0] for n in wanted if n != old)


def test_a_kept_name_that_changed_meaning_gives_the_note_of_the_issue(tmp_path):
    reg, problems, notes = _load(tmp_path, "DEC_DEPTH_KP 2.5\nFS_GCS_TIMEOUT 3\nFS_GCS_ENABLE 1\n")
    assert problems == [] and reg["FS_GCS_ENABLE"] == 4 and reg["FS_GCS_TIMEOUT"] == 3
    assert notes == [f"{tmp_path / 'old.param'}:3: FS_GCS_ENABLE 1 (format 1: surface) "
                     "read as 4 (surface)"]


@pytest.mark.parametrize("text, wanted, notes", [
    ("FS_LEAK_ACTION 0\nFS_LEAK_ENABLE 1\n", {"FS_LEAK_ENABLE": 1}, 1),
    ("FS_LEAK_ENABLE 1\nFS_LEAK_ACTION 0\n", {"FS_LEAK_ENABLE": 1}, 1),
    ("FS_LEAK_ACTION 1\nFS_LEAK_ENABLE 0\n", {"FS_LEAK_ENABLE": 0}, 1),
    ("FS_BATT_ENABLE 0\nFS_BATT_LOW_V 22\nFS_BATT_CRIT_V 21\n",
     {"BATT_LOW_VOLT": 0, "BATT_CRT_VOLT": 0}, 3),
    ("FS_BATT_CRIT_V 21\nFS_BATT_LOW_V 22\nFS_BATT_ENABLE 0\n",
     {"BATT_LOW_VOLT": 0, "BATT_CRT_VOLT": 0}, 3),
    ("FS_BATT_ENABLE 1\nFS_BATT_LOW_V 22\n", {"BATT_LOW_VOLT": 22, "BATT_CRT_VOLT": 21.2}, 2),
], ids=["leak warn only", "leak warn only, other order", "leak off", "battery off",
        "battery off, other order", "battery on"])
def test_old_parameters_read_together_whatever_their_order(tmp_path, text, wanted, notes):
    """FS_LEAK_ENABLE with FS_LEAK_ACTION, FS_BATT_ENABLE with the voltages: one meaning, and a
    note for each line but FS_LEAK_ENABLE's when it keeps its value (1 and warn, 0 and off)."""
    reg, problems, said = _load(tmp_path, text)
    assert problems == [] and {n: reg[n] for n in wanted} == wanted
    assert len(said) == notes, said


def test_a_migrated_file_saved_again_is_of_todays_format_and_read_as_it_is(tmp_path):
    """Re-saved (as the autopilot keeps it), the file starts with the version line and has only
    today's names; read again it gives the same values and no note."""
    old = "".join(f"{n} {v:g}\n" for n, v in [("FS_GCS_ENABLE", 0), ("FS_PILOT_ENABLE", 0),
                                              ("FS_LEAK_ENABLE", 1), ("FS_LEAK_ACTION", 0),
                                              ("FS_BATT_LOW_V", 22.5), ("FS_BATT_ACTION", 0),
                                              ("FS_EKF_ENABLE", 0)])
    reg, problems, notes = _load(tmp_path, old)
    assert problems == [] and len(notes) == 5  # FS_GCS_ENABLE 0 and FS_LEAK_ENABLE 1 stay
    path = tmp_path / "new.param"
    save_changed_params(reg, path)
    lines = path.read_text().splitlines()
    assert lines[0] == FORMAT_LINE == "# rov-params-format 2"
    names = {line.split()[0] for line in lines[1:]}
    assert names == {"FS_GCS_ENABLE", "FS_PILOT_INPUT", "FS_LEAK_ENABLE", "BATT_LOW_VOLT",
                     "BATT_FS_CRT_ACT", "FS_EKF_ACTION"}
    again, notes = ParamRegistry(), []
    assert again.load(path, notes) == [] and notes == []
    assert again.values == reg.values


def test_a_file_with_the_version_line_is_not_migrated_again(tmp_path):
    """FS_GCS_ENABLE 1 and FS_LEAK_ENABLE 1 in today's format are "warn only", as written."""
    reg, problems, notes = _load(tmp_path, f"{FORMAT_LINE}\nFS_GCS_ENABLE 1\nFS_LEAK_ENABLE 1\n")
    assert problems == [] and notes == []
    assert (reg["FS_GCS_ENABLE"], reg["FS_LEAK_ENABLE"]) == (1, 1)


def test_an_old_name_in_a_file_of_todays_format_is_read_unless_the_file_says_it_itself(
        tmp_path):
    """Old names mean one thing in any file; today's name, when the file also sets it, wins."""
    reg, problems, notes = _load(
        tmp_path, f"{FORMAT_LINE}\nFS_PILOT_ENABLE 0\nBATT_LOW_VOLT 22\nFS_BATT_LOW_V 21\n")
    assert problems == [] and reg["FS_PILOT_INPUT"] == 0 and reg["BATT_LOW_VOLT"] == 22
    assert len(notes) == 2 and "read as FS_PILOT_INPUT 0 (off)" in notes[0]
    assert "not read: the file sets BATT_LOW_VOLT (line 3) itself" in notes[1]


def _mavproxy_dump(values: dict[str, float]) -> str:
    """What MAVProxy's `param save` writes: every parameter, sorted, no comment of ours."""
    return "".join(f"{n:<16.16s} {v:f}\n" for n, v in sorted(values.items()))


def _qgc_dump(values: dict[str, float]) -> str:
    """What QGroundControl's "save to file" writes: its header, then tab-separated lines."""
    head = "# Onboard parameters for Vehicle 1\n#\n# Vehicle-Id Component-Id Name Value Type\n"
    return head + "".join(f"1\t1\t{n}\t{v:.18g}\t9\n" for n, v in sorted(values.items()))


@pytest.mark.parametrize("dump", [_mavproxy_dump, _qgc_dump], ids=["MAVProxy", "QGroundControl"])
def test_stock_tools_files_of_a_vehicle_running_todays_format_are_read_as_they_are(
        tmp_path, dump):
    """A full dump by MAVProxy or QGroundControl has no version line but names SYSID_MYGCS and
    the other new parameters: FS_GCS_ENABLE 1 is read as "warn only", with one note saying why."""
    values = ParamRegistry().values | {"FS_GCS_ENABLE": 1.0, "FS_LEAK_ENABLE": 1.0}
    reg, problems, notes = _load(tmp_path, dump(values))
    assert problems == [] and reg.values == values
    assert len(notes) == 1 and "read as format 2" in notes[0] and "FS_" in notes[0]


@pytest.mark.parametrize("dump", [_mavproxy_dump, _qgc_dump], ids=["MAVProxy", "QGroundControl"])
def test_stock_tools_files_of_a_vehicle_before_the_change_are_migrated(tmp_path, dump):
    """A full dump of a format-1 vehicle: every old parameter at its old default keeps the old
    default behaviour, which is today's default behaviour."""
    old_defaults = {"SYSID_THISMAV": 1.0, "FS_GCS_ENABLE": 1.0, "FS_GCS_TIMEOUT": 2.0,
                    "FS_PILOT_ENABLE": 1.0, "FS_PILOT_TIMEOUT": 1.0, "FS_LEAK_ENABLE": 1.0,
                    "FS_LEAK_ACTION": 1.0, "FS_BATT_ENABLE": 1.0, "FS_BATT_LOW_V": 21.8,
                    "FS_BATT_CRIT_V": 21.2, "FS_BATT_ACTION": 1.0, "FS_EKF_ENABLE": 1.0,
                    "FS_BOARD_TIMEOUT": 0.2}
    reg, problems, notes = _load(tmp_path, dump(old_defaults))
    assert problems == []
    assert reg.values == pytest.approx(ParamRegistry().values)
    assert len(notes) == len([n for n in old_defaults if n in CHANGES])


def test_a_value_the_old_format_did_not_have_is_refused_with_the_way_out(tmp_path):
    """FS_GCS_ENABLE 3 in a file without the version line: not a format-1 value; skipped (the
    default holds), and the problem says which line makes a file today's format."""
    reg, problems, notes = _load(tmp_path, "FS_GCS_ENABLE 3\nFS_LEAK_ACTION 0.5\n")
    assert reg["FS_GCS_ENABLE"] == 4 and reg["FS_LEAK_ENABLE"] == 2 and notes == []
    assert len(problems) == 2
    assert "FS_GCS_ENABLE 3 is not a format-1 value (0 off, 1 surface)" in problems[0]
    assert FORMAT_LINE in problems[0]


def test_a_file_of_a_newer_format_is_not_read(tmp_path):
    reg, problems, notes = _load(tmp_path, "# rov-params-format 3\nFS_GCS_TIMEOUT 7\n")
    assert reg["FS_GCS_TIMEOUT"] == 2.0 and notes == []
    assert len(problems) == 1 and "format 3 is newer" in problems[0]


def test_without_a_notes_list_the_notes_come_with_the_problems(tmp_path):
    """Callers that only print what load() returns still show every note."""
    path = tmp_path / "old.param"
    path.write_text("FS_PILOT_ENABLE 0\n")
    lines = ParamRegistry().load(path)
    assert len(lines) == 1 and "FS_PILOT_INPUT" in lines[0]


@pytest.mark.parametrize("old", [n for n, c in CHANGES.items() if not c.kept])
def test_setting_an_old_name_is_refused_with_the_new_one(old):
    """As a PARAM_SET does (ParamServer.set): the refusal names what to use, and fits a
    STATUSTEXT after "refused: "."""
    with pytest.raises(ParamError) as e:
        ParamRegistry().set(old, 1)
    text = str(e.value)
    assert text.startswith(f"{old}: now ") and len(f"refused: {text}") <= 50
    assert any(n.split("_")[0] in text for n in CHANGES[old].new)


def test_the_table_names_only_parameters_that_exist_today_and_old_ones_that_do_not():
    reg = ParamRegistry()
    for change in CHANGES.values():
        assert all(n in reg for n in change.new), change.old
        assert (change.old in reg) is change.kept
    assert FORMAT2_ONLY <= set(reg)
    for name, meanings in MEANINGS.items():
        for value in meanings:
            reg.defs[name].check(value)


def test_a_rename_added_to_the_table_is_read_with_a_note(tmp_path, monkeypatch):
    """How another parameter would be renamed (say JS_GAIN_MAX, once called PILOT_GAIN_MAX):
    one entry in CHANGES."""
    monkeypatch.setitem(CHANGES, "PILOT_GAIN_MAX", renamed("PILOT_GAIN_MAX", "JS_GAIN_MAX"))
    reg, problems, notes = _load(tmp_path, f"{FORMAT_LINE}\nPILOT_GAIN_MAX 0.7\n")
    assert problems == [] and reg["JS_GAIN_MAX"] == 0.7
    assert notes == [f"{tmp_path / 'old.param'}:2: PILOT_GAIN_MAX 0.7 read as JS_GAIN_MAX 0.7"]
    assert param_migration.replaced("PILOT_GAIN_MAX") == "PILOT_GAIN_MAX: now JS_GAIN_MAX"


def test_rov_params_check_prints_the_notes_and_passes_a_migrated_file(tmp_path, capsys):
    path = tmp_path / "old.param"
    path.write_text("FS_GCS_ENABLE 1\n")
    assert main(["params", "--check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "FS_GCS_ENABLE 1 (format 1: surface) read as 4 (surface)" in out
    assert "0 problem(s)" in out


def test_rov_autopilot_prints_how_it_read_an_old_params_file(tmp_path, capsys):
    path = tmp_path / "old.param"
    path.write_text("FS_BATT_ACTION 0\n")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a port no one uses
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["autopilot", "--params", str(path), "--board", f"udpin:127.0.0.1:{port}",
                 "--gcs", "udpout:127.0.0.1:9", "--duration", "0"]) == 0
    out = capsys.readouterr().out
    assert ("rov autopilot: " f"{path}:1: FS_BATT_ACTION 0 (format 1: warn only) read as "
            "BATT_FS_CRT_ACT 0 (warn only)") in out


def test_a_param_set_of_an_old_name_over_mavlink_is_refused_with_the_new_name():
    """What QGroundControl or MAVProxy sends from an old parameter file: refused, counted, and
    the STATUSTEXT names the parameter to use; nothing changes."""
    from rovlink.endpoint import Endpoint
    from rovlink.links import MemoryTransport
    from rovlink.param_server import ParamServer
    from rovlink.protocol import mavlink

    a, b = MemoryTransport.pair()
    reg = ParamRegistry()
    server = ParamServer(reg, Endpoint(a, 1, 1))
    gcs = Endpoint(b, 255, 190)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"FS_PILOT_ENABLE", 0.0,
                                      mavlink.MAV_PARAM_TYPE_REAL32))
    for m in server.endpoint.recv():
        server.handle(m)
    (text,) = gcs.recv()
    assert text.get_type() == "STATUSTEXT" and text.severity == mavlink.MAV_SEVERITY_WARNING
    assert text.text == "refused: FS_PILOT_ENABLE: now FS_PILOT_INPUT"
    assert server.refused == 1 and reg.values == ParamRegistry().values
