"""rov reestimate over a dive with calibrations and parameter changes: the node's estimate, bit
for bit, because the tlog's ROV_CHANGE records are made again where the node made them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rovtest.turns import HandTurns, turn_by_hand

from autopilot.changes import param_name
from autopilot.cli import main
from autopilot.lockstep import Lockstep
from autopilot.offline.reestimate import reestimate
from rovcore.param_migration import FORMAT_LINE
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader, TlogWriter
from sitl.sensors import SensorConfig

#: The simulated compass's hard iron, far from the estimator's defaults: the compass
#: calibration changes the heading the estimator gives.
HARD_IRON_UT = (14.0, -9.0, 11.0)
#: The parameter changes the dive makes, in order, by every path: PARAM_SET, the level and
#: pressure calibrations' results, the compass calibration accepted, the registry set directly
#: (Lockstep.arm_now's CTL_TYPE), Autopilot.set_param.
CHANGED = ("EKF_P_ATM", "EKF_ACC_BY", "EKF_MAG_NSE", "LQ_LAM2_D", "EKF_MAG_HX", "EKF_MAG_HY",
           "EKF_MAG_HZ", "CTL_TYPE", "WATER_RHO", "EKF_MAG_NSE")
#: Faster turns than an operator's (rovtest.turns' defaults): the same cells, half the frames.
QUICK_TURNS = HandTurns(yaw_rate_deg_s=60.0, turn_s=6.5, tilt_s=1.0)
SIGNALS = {"t": "t_s", "roll": "roll_rad", "pitch": "pitch_rad", "yaw": "yaw_rad",
           "depth": "depth_m", "depth_sd": "depth_sd_m"}


def _param_set(loop: Lockstep, name: str, value: float) -> None:
    loop.gcs.send(loop.gcs.mav.param_set_encode(1, 1, name.encode(), value,
                                                mavlink.MAV_PARAM_TYPE_REAL32))


@pytest.fixture(scope="module")
def calibrated_dive(tmp_path_factory):
    """A pool dive as it starts at the pool, logged as the autopilot logs it: level and
    pressure calibrations at the surface, PARAM_SETs of estimator, sensor and controller
    parameters (and one refused), a compass calibration turned by hand and accepted, then
    a dive to 0.8 m with a turn and more parameter changes on the way.  Returns the tlog, the
    node's estimate of every frame and the STATUSTEXTs."""
    path = tmp_path_factory.mktemp("changes") / "calibrated.tlog"
    loop = Lockstep(gcs_log=False, tlog=path, seed=11, start_pos_ned=(0.0, 0.0, 0.1),
                    sensors=SensorConfig(hard_iron=HARD_IRON_UT))
    node: list = []
    loop.step = _recording(loop.step, loop, node)  # what run() and turn_by_hand() call
    run = loop.run
    run(0.5)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1, 0, 2)  # pressure, level
    run(2.2)
    _param_set(loop, "EKF_MAG_NSE", 0.07)  # an estimator parameter
    _param_set(loop, "EKF_MAG_NSE", 1e9)  # refused: no change
    _param_set(loop, "LQ_LAM2_D", 0.09)  # a controller's: the estimator reads it not
    run(0.3)
    loop.send_command(mavlink.MAV_CMD_DO_START_MAG_CAL, 0, 0, 0, 0, 0)  # no autosave
    run(0.05)
    turn_by_hand(loop, QUICK_TURNS)
    run(0.5)
    loop.send_command(mavlink.MAV_CMD_DO_ACCEPT_MAG_CAL, 0)
    run(0.5)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)  # CTL_TYPE set on the registry itself
    loop.ap.refi.refs.depth = 0.8
    run(2.0)
    _param_set(loop, "WATER_RHO", 1010.0)  # a sensor parameter, mid-dive
    loop.ap.refi.refs.yaw = math.radians(40)
    run(1.5)
    loop.ap.set_param("EKF_MAG_NSE", 0.06)  # the node's own path
    run(1.5)
    loop.close()
    texts = [text for _, text in loop.statustexts]
    return path, node, texts


def _recording(step, loop, node):
    """``loop.step`` that keeps the node's estimate of every frame it stepped in ``node``
    (so that ``turn_by_hand``, which calls ``loop.step``, is recorded too)."""
    def recorded() -> None:
        frames = loop.ap.counters.frames
        step()
        if loop.ap.counters.frames != frames:
            node.append(loop.ap.frame.estimate)
    return recorded


def _assert_bit_identical(series, node) -> None:
    assert len(series["t"]) == len(node)
    for key, name in SIGNALS.items():
        np.testing.assert_array_equal(series[key], np.array([getattr(e, name) for e in node]),
                                      err_msg=key)
    np.testing.assert_array_equal(series["q"], np.array([e.quat_nb for e in node]))


def _strip_changes(src, dst) -> int:
    """Copy the tlog ``src`` to ``dst`` without its ROV_CHANGE records (a log as the node
    wrote it before them); return how many were left out."""
    left_out = 0
    with TlogWriter(dst) as out:
        for t, msg in TlogReader(src):
            if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_ROV_CHANGE:
                left_out += 1
            else:
                out.write(bytes(msg.get_msgbuf()), t)
    return left_out


def _last_change_record(data: bytes, name: bytes) -> int:
    """Byte offset of the last ROV_CHANGE frame of parameter ``name`` in a tlog's bytes (not a
    PARAM_SET or PARAM_VALUE of it)."""
    header, id_bytes = 10, mavlink.MAVLINK_MSG_ID_ROV_CHANGE.to_bytes(3, "little")
    name_at = 8 + 8 + 4 + 1  # param_id after time_usec, value, seq and kind (MAVLink's order)
    at = len(data)
    while (at := data.rfind(name, 0, at)) >= 0:
        start = at - name_at - header
        if data[start] == 0xFD and data[start + 7:start + 10] == id_bytes:
            return start
    raise AssertionError(f"no ROV_CHANGE record of {name!r}")


def test_the_dive_did_calibrate_and_change_parameters(calibrated_dive):
    path, _, texts = calibrated_dive
    said = " | ".join(texts)
    for calibrated in ("calibrated: EKF_P_ATM", "calibrated: EKF_ACC_BY",
                       "calibrated: EKF_MAG_H"):
        assert calibrated in said
    assert "refused: EKF_MAG_NSE" in said
    records = [m for _, m in TlogReader(path, only={mavlink.MAVLINK_MSG_ID_ROV_CHANGE})]
    kinds = [m.kind for m in records]
    for kind in (mavlink.ROV_CHANGE_LEVEL_START, mavlink.ROV_CHANGE_SURFACE_START,
                 mavlink.ROV_CHANGE_LEVEL_RESULT, mavlink.ROV_CHANGE_SURFACE_RESULT,
                 mavlink.ROV_CHANGE_MAG_CAL_ACCEPTED):
        assert kinds.count(kind) == 1, kind
    start = records[0]
    assert (start.kind, start.seq, start.time_usec) == (mavlink.ROV_CHANGE_START, 0, 0)
    assert [m.seq for m in records] == list(range(len(records)))
    changes = records[1 + int(start.value):]
    assert [m.param_id for m in changes if m.kind == mavlink.ROV_CHANGE_PARAM] == list(CHANGED)
    assert all(m.time_usec > 0 for m in changes)  # each after the frame it followed


def test_reestimate_gives_the_calibrated_dives_estimate_bit_for_bit(calibrated_dive):
    path, node, _ = calibrated_dive
    r = reestimate(path)
    _assert_bit_identical(r.series, node)
    assert r.notes == [f"replayed from the log: the start parameters, {len(CHANGED)} parameter "
                       "changes, 2 calibrations (1 level, 1 pressure), 1 compass calibration"]
    # what the node logged (ROV_STATE, float32 on the wire) is that same estimate
    by_t = {round(t * 1e6): i for i, t in enumerate(r.series["t"])}
    states = [(m.time_usec, m.q) for _, m in TlogReader(
        path, only={mavlink.MAVLINK_MSG_ID_ROV_STATE}) if m.source == mavlink.ROV_STATE_ESTIMATE]
    assert len(states) > 100
    for t_us, q in states:
        np.testing.assert_array_equal(np.float32(q), np.float32(r.series["q"][by_t[t_us]]))


def test_the_command_line_gives_the_same_arrays_and_says_what_it_replayed(calibrated_dive,
                                                                          tmp_path, capsys):
    path, node, _ = calibrated_dive
    out = tmp_path / "re.npz"
    assert main(["reestimate", str(path), "-o", str(out), "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert f"replayed from the log: the start parameters, {len(CHANGED)} parameter" in text
    with np.load(out) as z:
        _assert_bit_identical(z, node)


def test_a_parameter_on_the_command_line_wins_over_the_logged_one(calibrated_dive, capsys):
    path, node, _ = calibrated_dive
    assert main(["reestimate", str(path), "--param", "EKF_MAG_NSE=0.5", "--no-plot",
                 "-o", str(path.with_suffix(".pinned.npz"))]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "command line" in line]
    assert len(lines) == 1
    assert "EKF_MAG_NSE=0.5" in lines[0] and "0.052 at the start" in lines[0]
    assert "0.07 at" in lines[0] and "0.06 at" in lines[0]
    with np.load(path.with_suffix(".pinned.npz")) as z:
        yaw = np.array([e.yaw_rad for e in node])
        assert np.max(np.abs(z["yaw"] - yaw)) > 1e-4


def test_without_the_change_records_the_old_difference_comes_back_and_is_said(
        calibrated_dive, tmp_path, capsys):
    path, node, _ = calibrated_dive
    stripped = tmp_path / "stripped.tlog"
    assert _strip_changes(path, stripped) > 200
    r = reestimate(stripped)
    assert len(r.notes) == 1 and r.notes[0].startswith("no change records in this log")
    worst = {key: np.nanmax(np.abs(r.series[key] - np.array([getattr(e, name) for e in node])))
             for key, name in SIGNALS.items() if key != "t"}
    # the calibrations, the compass's above all, are not replayed: a difference, as before
    assert worst["yaw"] > math.radians(1.0) and worst["depth"] > 1e-3, worst
    assert main(["reestimate", str(stripped), "--no-plot", "-o", str(tmp_path / "s.npz")]) == 0
    said = [line for line in capsys.readouterr().out.splitlines() if "change records" in line]
    assert len(said) == 1 and "not replayed" in said[0]


def test_a_damaged_change_record_is_said_and_the_rest_replayed(calibrated_dive, tmp_path):
    path, node, _ = calibrated_dive
    data = bytearray(path.read_bytes())
    at = _last_change_record(data, b"WATER_RHO")  # the mid-dive change, not the start's
    data[at + 12:at + 20] = b"\x00" * 8  # its CRC fails: the record is lost
    damaged = tmp_path / "damaged.tlog"
    damaged.write_bytes(bytes(data[:-5]))  # and a cut tail
    r = reestimate(damaged)
    assert r.damage and r.damage[-1].reason.startswith("truncated")
    lost = [n for n in r.notes if "lost to damage" in n]
    assert len(lost) == 1 and lost[0].startswith("1 change record lost")
    depth = np.array([e.depth_m for e in node])
    n = len(r.series["t"])
    assert n >= len(node) - 1
    # up to the lost change the replay is the flight; after it the density differs
    np.testing.assert_array_equal(r.series["depth"][:n // 2], depth[:n // 2])
    assert np.nanmax(np.abs(r.series["depth"][:n] - depth[:n])) > 0


def _param_files(path, folder):
    """The dive's parameters as .param files: ``start.param`` as the node started (a full dump
    taken before the dive) and ``end.param`` as it ended (the vehicle's own kept file, with the
    calibration results and the dive's PARAM_SETs); and the names whose values differ.

    The values are written by repr, not by the registry's 9 digits, so that the start file
    holds the very doubles the node started with."""
    records = [m for _, m in TlogReader(path, only={mavlink.MAVLINK_MSG_ID_ROV_CHANGE})]
    n = int(records[0].value)
    start = {param_name(m): m.value for m in records[1:1 + n]}
    end = dict(start)
    for m in records[1 + n:]:
        if m.kind == mavlink.ROV_CHANGE_PARAM:
            end[param_name(m)] = m.value
    for name, values in (("start", start), ("end", end)):
        lines = [f"{k} {v!r}" for k, v in sorted(values.items())]
        (folder / f"{name}.param").write_text("\n".join([FORMAT_LINE, *lines]) + "\n")
    return folder / "start.param", folder / "end.param", [k for k in start if end[k] != start[k]]


def test_a_full_parameter_dump_is_the_start_and_the_logged_changes_are_still_made(
        calibrated_dive, tmp_path, capsys):
    """--params FILE with every parameter as the vehicle was set up gives the flight bit for
    bit: the file stands in for the start records, it does not freeze the calibrations."""
    path, node, _ = calibrated_dive
    start, _, _ = _param_files(path, tmp_path)
    out = tmp_path / "dump.npz"
    assert main(["reestimate", str(path), "--params", str(start), "-o", str(out),
                 "--no-plot"]) == 0
    printed = capsys.readouterr().out
    assert (f"replayed from the log: the start parameters, {len(CHANGED)} parameter changes, "
            "2 calibrations (1 level, 1 pressure), 1 compass calibration\n") in printed
    assert "wins over the log" not in printed and "parameter file" not in printed
    with np.load(out) as z:
        _assert_bit_identical(z, node)


def test_the_vehicles_end_of_dive_file_moves_only_the_start_and_says_so_in_one_line(
        calibrated_dive, tmp_path, capsys):
    """The vehicle's kept .param file holds the dive's calibration results: the replay starts
    with them, the logged calibrations and changes are made as on the vehicle, and one line
    names every parameter whose start differs from the log's."""
    path, node, _ = calibrated_dive
    _, end, differ = _param_files(path, tmp_path)
    assert set(differ) == set(CHANGED)
    lines = end.read_text().splitlines()[1:]  # after the format line
    r = reestimate(path, start={k: float(v) for k, v in map(str.split, lines)})
    assert r.notes[0] == (f"replayed from the log: the start parameters, {len(CHANGED)} "
                          "parameter changes, 2 calibrations (1 level, 1 pressure), 1 compass "
                          "calibration")
    started = [n for n in r.notes if "parameter file" in n]
    assert len(started) == 1 and "\n" not in started[0]
    assert started[0].startswith(f"started from the parameter file, not the log's start, for "
                                 f"{len(differ)} parameters: CTL_TYPE=1 (the log: 0); ")
    assert all(name in started[0] for name in differ) and "…" not in started[0], started[0]
    assert not [n for n in r.notes if "wins over the log" in n]
    # the estimator starts from other values, so the estimate is not the flight's
    yaw = np.array([e.yaw_rad for e in node])
    assert np.max(np.abs(r.series["yaw"] - yaw)) > 0


def test_a_param_wins_over_the_files_start_and_over_every_logged_change(calibrated_dive,
                                                                       tmp_path, capsys):
    path, node, _ = calibrated_dive
    start, _, _ = _param_files(path, tmp_path)
    assert main(["reestimate", str(path), "--params", str(start), "--param", "EKF_MAG_NSE=0.5",
                 "--no-plot", "-o", str(tmp_path / "both.npz")]) == 0
    printed = capsys.readouterr().out.splitlines()
    wins = [line for line in printed if "wins over the log" in line]
    assert len(wins) == 1 and wins[0].startswith("  the command line wins over the log for "
                                                 "EKF_MAG_NSE=0.5 (the log: 0.052 at the start, "
                                                 "0.07 at "), wins
    assert not [line for line in printed if "parameter file" in line]  # its start is the log's
    with np.load(tmp_path / "both.npz") as z:
        yaw = np.array([e.yaw_rad for e in node])
        assert np.max(np.abs(z["yaw"] - yaw)) > 1e-4


def _record(seq: int, kind: int, time_usec: int = 0, name: str = "", value: float = math.nan):
    return mavlink.MAVLink_rov_change_message(time_usec, value, seq, kind, name.encode())


def test_changes_this_version_cannot_make_or_place_are_said_once_each():
    from autopilot.frame import FrameStepper
    from autopilot.offline.changes import ChangeReplay
    from rovcore.params import ParamRegistry
    from rovcore.vehicle import Vehicle

    params = ParamRegistry()
    replay = ChangeReplay(FrameStepper(params, Vehicle.load()))
    P, LEVEL = mavlink.ROV_CHANGE_PARAM, mavlink.ROV_CHANGE_LEVEL_START
    replay.record(_record(0, mavlink.ROV_CHANGE_START, value=1.0))
    replay.record(_record(1, P, name="OLD_NAME", value=1.0))  # a parameter since renamed
    replay.stepped(10_000)
    replay.record(_record(2, P, 10_000, "EKF_MAG_NSE", 5.0))  # out of today's range
    replay.record(_record(3, LEVEL, 10_000, value=-3.0))  # a damaged count
    replay.record(_record(4, P, 20_000, "EKF_MAG_NSE", 0.2))  # names a frame not yet stepped
    replay.record(_record(4, P, 10_000, "EKF_MAG_NSE", 0.3))  # the same seq again
    replay.finish()
    notes = replay.notes()
    assert notes[0].startswith("replayed from the log: the start parameters, 2 parameter")
    said = " | ".join(notes[1:])
    assert "3 logged changes could not be made here (first: no parameter 'OLD_NAME'" in said
    assert "2 change records after another board frame" in said
    assert len(notes) == 3
    assert params["EKF_MAG_NSE"] == 0.3  # what could be made was made, in the log's order


def test_a_files_start_stands_in_for_each_start_and_many_names_stay_one_line():
    """ChangeReplay(start=...): the file's values at the first START in place of the log's, the
    log's changes made on them, and at a later START (a node that started again on its kept
    values: a tlog appended to) the file's with those changes kept, a pinned value winning
    over both; thirty-one names overridden make one line with the count, the first names and
    "…"."""
    from autopilot.frame import FrameStepper
    from autopilot.offline.changes import _LINE_MAX, ChangeReplay
    from rovcore.params import ParamRegistry
    from rovcore.vehicle import Vehicle

    params = ParamRegistry()
    free = [d.name for d in params.defs.values() if not d.integer and d.values is None
            and d.min < d.default and d.name not in ("EKF_MAG_NSE", "WATER_RHO")][:30]
    assert len(free) == 30
    start = {name: params.defs[name].min for name in free}
    start |= {"EKF_MAG_NSE": 0.3, "WATER_RHO": 1020.0}
    replay = ChangeReplay(FrameStepper(params, Vehicle.load()), {"WATER_RHO": 1005.0},
                          start=start)
    P = mavlink.ROV_CHANGE_PARAM

    def node_started(seq: int, nse: float) -> int:
        replay.record(_record(seq, mavlink.ROV_CHANGE_START, value=len(free) + 2.0))
        for i, name in enumerate(free, seq + 1):
            replay.record(_record(i, P, name=name, value=params.defs[name].default))
        replay.record(_record(seq + len(free) + 1, P, name="EKF_MAG_NSE", value=nse))
        replay.record(_record(seq + len(free) + 2, P, name="WATER_RHO", value=1000.0))
        return seq + len(free) + 3

    seq = node_started(0, 0.05)
    assert all(params[name] == start[name] for name in free)
    assert (params["EKF_MAG_NSE"], params["WATER_RHO"]) == (0.3, 1005.0)
    replay.stepped(10_000)
    replay.record(_record(seq, P, 10_000, "EKF_MAG_NSE", 0.2))  # a change: made on the file's
    replay.record(_record(seq + 1, P, 10_000, "WATER_RHO", 1010.0))  # pinned: not made
    assert (params["EKF_MAG_NSE"], params["WATER_RHO"]) == (0.2, 1005.0)
    replay.stepped(0)  # the node started again, and logged its start (its kept 0.25)
    node_started(0, 0.25)
    # the file's 0.3 with the change to 0.2 since: what it kept, had it started from the file
    assert (params["EKF_MAG_NSE"], params["WATER_RHO"]) == (0.2, 1005.0)
    assert all(params[name] == start[name] for name in free)
    replay.finish()
    notes = replay.notes()
    assert notes[0] == ("replayed from the log: the start parameters, 1 parameter change, "
                        "0 calibrations (0 level, 0 pressure), 0 compass calibrations")
    started = [n for n in notes if n.startswith("started from the parameter file")]
    assert len(started) == 1 and len(started[0]) <= _LINE_MAX and started[0].endswith(", …")
    assert started[0].startswith("started from the parameter file, not the log's start, for 31 "
                                 f"parameters: {free[0]}=")
    assert notes[-1] == ("the command line wins over the log for WATER_RHO=1005 (the log: 1000 "
                         "at the start, 1010 at 0.01 s, 1000 at the start)")
    assert len(notes) == 3
