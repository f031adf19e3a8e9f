"""``rov report``: the series it extracts from a tlog, the PNG and HTML it writes, bad logs."""

import base64
import math
import re
from pathlib import Path

import numpy as np
import pytest

from autopilot.cli import main
from logtools import dive_data, report
from rovcore import UserError
from rovcore.kinematics import quat_from_euler
from rovlink.protocol import (
    COMP_AUTOPILOT,
    COMP_BOARD,
    COMP_GCS,
    DIALECT_VERSION,
    MOTOR_NAMES,
    mavlink,
)
from rovlink.tlog import TlogReader, TlogWriter

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
T0 = 1767225600.0  # log stamps start here, s since the epoch
F32 = 1e-6  # MAVLink floats are float32


def depth_of(t):
    return 0.1 * t


def euler_of(t):
    return (0.05, -0.1, 0.3 + 0.02 * t)


def codes_of(k):
    return [(127 + k + i) % 256 for i in range(5)]


AMPS = [1.0, 2.0, 3.0, 4.0, 5.0]  #: the motor currents of a known dive with power, A


def write_known_dive(path, duration_s=10.0, manual_until_s=3.0, vehicle=True, truth=True,
                     power=False):
    """A tlog of known signals, 10 Hz, as an autopilot, a board, a GCS and a second vehicle.

    Vehicle 1: depth 0.1·t m, attitude :func:`euler_of`, LQ reference depth 0.5 m, motor codes
    :func:`codes_of` (the relays on only while armed), MANUAL and disarmed until
    ``manual_until_s`` then ALT_HOLD armed, a NOTICE at 3 s and a CRITICAL at 6 s.  The GCS
    (system 255) sends a different reference and vehicle 2 a different depth: neither may
    leak into vehicle 1's report.  With ``power``, the board (as the SITL) says motor i draws
    :data:`AMPS` [i] at 24 V throughout.
    """
    ap = mavlink.MAVLink(None, srcSystem=1, srcComponent=COMP_AUTOPILOT)
    board = mavlink.MAVLink(None, srcSystem=1, srcComponent=COMP_BOARD)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=COMP_GCS)
    other = mavlink.MAVLink(None, srcSystem=2, srcComponent=COMP_AUTOPILOT)
    with TlogWriter(path) as w:
        for k in range(int(duration_s * 10) + 1):
            t = k / 10
            stamp = T0 + t
            armed = t >= manual_until_s
            if k % 10 == 0 and vehicle:
                mode = mavlink.ROV_MODE_ALT_HOLD if armed else mavlink.ROV_MODE_MANUAL
                base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                    mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
                w.write(ap.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                            mavlink.MAV_AUTOPILOT_GENERIC, base, mode,
                                            mavlink.MAV_STATE_ACTIVE,
                                            DIALECT_VERSION).pack(ap), stamp)
                w.write(board.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                               mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE).pack(board), stamp)
                w.write(gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, mavlink.MAV_STATE_ACTIVE).pack(gcs), stamp)
                w.write(gcs.rov_lq_ref_encode(1, 1, 0, 0, 9.0, 0, 0, 0, 0).pack(gcs), stamp)
            if vehicle:
                q = list(quat_from_euler(*euler_of(t)))
                w.write(ap.rov_state_encode(int(t * 1e6), mavlink.ROV_STATE_ESTIMATE, q,
                                            [0, 0, 0], [math.nan, math.nan, depth_of(t)],
                                            [0, 0, 0.1], [0, 0, 0]).pack(ap), stamp)
                w.write(ap.rov_motor_command_encode(k, codes_of(k), 7 if armed else 0,
                                                    0).pack(ap), stamp)
                w.write(other.rov_state_encode(int(t * 1e6), mavlink.ROV_STATE_ESTIMATE,
                                               [1, 0, 0, 0], [0, 0, 0], [0, 0, 5.0], [0, 0, 0],
                                               [0, 0, 0]).pack(other), stamp)
            if power:
                w.write(board.rov_sim_power_encode(int(t * 1e6), AMPS, 24.0).pack(board), stamp)
            if truth:
                q = list(quat_from_euler(0.0, 0.0, 0.3 + 0.02 * t))
                w.write(board.rov_state_encode(int(t * 1e6), mavlink.ROV_STATE_TRUTH, q,
                                               [0, 0, 0], [0, 0, depth_of(t) + 0.01],
                                               [0, 0, 0], [0, 0, 0]).pack(board), stamp)
            if k % 5 == 0 and vehicle:
                w.write(ap.rov_lq_ref_encode(255, 0, math.nan, math.nan, 0.5, 0.0, 0.3, 0,
                                             0).pack(ap), stamp)
            if k == 30 and vehicle:
                w.write(ap.statustext_encode(mavlink.MAV_SEVERITY_NOTICE,
                                             b"mode ALT_HOLD LQ").pack(ap), stamp)
            if k == 60 and vehicle:
                w.write(ap.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL,
                                             b"LEAK: surfacing").pack(ap), stamp)
    return path


@pytest.fixture(scope="module")
def known(tmp_path_factory):
    return write_known_dive(tmp_path_factory.mktemp("report") / "known.tlog")


def test_extracts_the_known_signals_of_vehicle_1(known):
    d = dive_data.extract(known)
    t = np.arange(101) / 10
    assert d.sysid == 1 and d.other_sysids == [2]
    assert d.duration_s == pytest.approx(10.0, abs=1e-5)
    np.testing.assert_allclose(d.depth.t, t, atol=1e-5)
    np.testing.assert_allclose(d.depth.v, depth_of(t), atol=F32)
    np.testing.assert_allclose(d.attitude.v, [euler_of(x) for x in t], atol=1e-5)
    np.testing.assert_allclose(d.depth_truth.v, depth_of(t) + 0.01, atol=F32)
    np.testing.assert_allclose(d.attitude_truth.v[:, 2], 0.3 + 0.02 * t, atol=1e-5)
    np.testing.assert_allclose(d.ref.v[:, 0], 0.5)  # the vehicle's, not the GCS's 9 m
    assert d.ref.source == "ROV_LQ_REF" and len(d.ref) == 21
    np.testing.assert_array_equal(d.motors.v, [codes_of(k) for k in range(101)])
    assert [(s.t_s, s.text, s.alarm) for s in d.texts] == [
        (pytest.approx(3.0, abs=1e-5), "mode ALT_HOLD LQ", False),
        (pytest.approx(6.0, abs=1e-5), "LEAK: surfacing", True)]
    assert d.max_depth() == pytest.approx(1.0, abs=F32)
    assert d.max_depth(truth=True) == pytest.approx(1.01, abs=F32)


def test_time_in_each_mode_comes_from_the_vehicles_heartbeats(known):
    modes = dive_data.extract(known).time_in_modes()
    assert modes == {"MANUAL": pytest.approx(3.0, abs=1e-5),
                     "ALT_HOLD": pytest.approx(7.0, abs=1e-5),  # no ROV_STATUS: controller?
                     "armed": pytest.approx(7.0, abs=1e-5)}  # the board's heartbeat is no mode


def test_a_log_from_before_the_renumbering_names_its_modes_right():
    """tests/data/dialect3_modes.tlog was recorded by the autopilot of dialect version 3
    (MANUAL 0, STABILIZE_DEC 1, STABILIZE_LQ 2, SURFACE 3): 1 s disarmed and 1 s armed in
    MANUAL around 1.5 s of each stabilised mode and 1 s of SURFACE.  Read by the HEARTBEAT's
    version, they are today's modes with the controller the old mode named."""
    d = dive_data.extract(Path(__file__).parents[1] / "data" / "dialect3_modes.tlog")
    modes = d.time_in_modes()
    assert list(modes) == ["MANUAL", "ALT_HOLD PID", "ALT_HOLD LQ", "SURFACE", "armed"]
    assert [round(v, 1) for v in modes.values()] == [2.0, 1.5, 1.5, 1.0, 5.0]


def test_thruster_activity_of_the_known_codes_while_powered_and_no_energy_without_currents(
        known, tmp_path):
    # Powered from 3 s (frame 30) to 10 s: 71 frames, each code ramping up a code a frame
    # from beyond the dead band's top, so never reversing.
    act = dive_data.extract(known).activity()
    assert act.minutes * 60 == pytest.approx(7.1, abs=1e-4)
    np.testing.assert_allclose(act.code_std, np.std(np.arange(71)))
    np.testing.assert_allclose(act.code_step_mean, 1.0)
    np.testing.assert_array_equal(act.reversals_per_min, 0.0)
    assert act.energy_wh_per_min is None  # no SITL currents in this log
    out, _ = report.write_report(known, tmp_path / "known.html")
    cells = dict(re.findall(r"<tr><th>(.*?)</th><td>(.*?)</td></tr>", out.read_text()))
    assert cells["code std, codes"] == " · ".join(f"{n} 20.5" for n in MOTOR_NAMES)
    assert not any("energy" in k for k in cells)


def test_thruster_energy_from_the_sitls_currents_while_powered(tmp_path, capsys):
    # 24 V × I A for the 7.1 s powered: 24·I/60 Wh per minute; the 3 s before do not count.
    log = write_known_dive(tmp_path / "power.tlog", power=True)
    act = dive_data.extract(log).activity()
    np.testing.assert_allclose(act.energy_wh_per_min, np.array(AMPS) * 24 / 60, rtol=1e-4)
    assert main(["report", str(log), "-o", str(tmp_path / "power.html")]) == 0
    energy = [line for line in capsys.readouterr().out.splitlines() if "thruster energy" in line]
    assert len(energy) == 1 and energy[0].endswith("total 6.0000"), energy


def test_sysid_picks_the_other_vehicle(known):
    d = dive_data.extract(known, sysid=2)
    np.testing.assert_allclose(d.depth.v, 5.0)
    assert d.other_sysids == [1] and not d.texts
    with pytest.raises(UserError, match="no system 7"):
        dive_data.extract(known, sysid=7)


def test_depth_is_what_the_autopilot_sent_the_gcs(dive):
    path, received = dive
    d = dive_data.extract(path)
    sent = [m for m in received if m.get_type() == "ROV_STATE"]
    assert len(sent) > 100
    np.testing.assert_array_equal(d.depth.v, [m.pos_ned[2] for m in sent])
    truth = [m for _, m in TlogReader(path)
             if m.get_type() == "ROV_STATE" and m.source == mavlink.ROV_STATE_TRUTH]
    np.testing.assert_array_equal(d.depth_truth.v, [m.pos_ned[2] for m in truth])
    # The estimate and the truth agree to a few cm on a vehicle that holds its depth.
    assert abs(np.median(d.depth.v[len(d.depth) // 2 :]) - np.median(d.depth_truth.v)) < 0.05
    modes = d.time_in_modes()
    assert modes["ALT_HOLD LQ"] == pytest.approx(2.0, abs=0.05)
    assert modes["armed"] == pytest.approx(2.0, abs=0.05)
    assert [s.text for s in d.texts] == ["mode ALT_HOLD LQ"]


def test_rov_report_writes_a_png_beside_the_log(dive, capsys):
    path, _ = dive
    assert main(["report", str(path)]) == 0
    png = path.with_suffix(".png")
    data = png.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 30_000
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1100, 1400)
    out = capsys.readouterr().out
    assert f"wrote {png}" in out and "ALT_HOLD LQ" in out
    # A lockstep log carries the SITL's motor currents: the thrusters' energy is given.
    assert "thruster activity over 2.0 s with the motors powered" in out
    assert "thruster energy (SITL currents), Wh per min" in out


def test_html_embeds_the_picture_and_the_summary(known, tmp_path):
    out, _ = report.write_report(known, tmp_path / "known.html")
    page = out.read_text()
    image = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert image and base64.b64decode(image.group(1))[:8] == PNG_SIGNATURE
    cells = dict(re.findall(r"<tr><th>(.*?)</th><td>(.*?)</td></tr>", page))
    assert cells["duration"] == "10.0 s"
    assert cells["max depth (estimate)"] == "1.00 m"
    assert cells["time in MANUAL"] == "3.0 s" and cells["time in ALT_HOLD"] == "7.0 s"
    assert cells["alarms (WARNING or worse)"] == "1"
    assert cells["damage"] == "none"
    assert "LEAK: surfacing" in page


def panels_without_data(fig) -> list[int]:
    """Indices of the panels (0 depth … 5 events) that say "no data"."""
    return [i for i, ax in enumerate(fig.axes) if any(t.get_text() == "no data"
                                                      for t in ax.texts)]


def test_missing_messages_leave_panels_saying_no_data(tmp_path):
    log = write_known_dive(tmp_path / "truth_only.tlog", vehicle=False)
    d = dive_data.extract(log)
    assert len(d.depth) == 0 and len(d.motors) == 0 and len(d.depth_truth) == 101
    assert panels_without_data(report.figure(d)) == [4, 5]  # motors, events; truth drawn
    assert d.time_in_modes() == {"unknown": pytest.approx(10.0, abs=1e-5)}
    assert math.isnan(d.max_depth())

    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=COMP_GCS)
    only_gcs = tmp_path / "only_gcs.tlog"
    with TlogWriter(only_gcs) as w:
        for k in range(3):
            w.write(gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0,
                                         0, mavlink.MAV_STATE_ACTIVE).pack(gcs), T0 + k)
    d = dive_data.extract(only_gcs)
    assert d.sysid is None and d.records == 3
    assert panels_without_data(report.figure(d)) == [0, 1, 2, 3, 4, 5]


def test_fallbacks_servo_output_and_vfr_hud(tmp_path):
    ap = mavlink.MAVLink(None, srcSystem=1, srcComponent=COMP_AUTOPILOT)
    log = tmp_path / "stock.tlog"
    with TlogWriter(log) as w:
        for k in range(20):
            w.write(ap.vfr_hud_encode(0, 0, 0, 0, -0.05 * k, 0).pack(ap), T0 + k / 10)
            w.write(ap.attitude_encode(k, 0.1, 0.2, 0.3, 0, 0, 0).pack(ap), T0 + k / 10)
            w.write(ap.servo_output_raw_encode(k, 0, 1100, 1500, 1900, 1500, 1500, 0, 0,
                                               0).pack(ap), T0 + k / 10)
    d = dive_data.extract(log)
    assert d.depth.source == "VFR_HUD" and d.motors.source == "SERVO_OUTPUT_RAW"
    np.testing.assert_allclose(d.depth.v, 0.05 * np.arange(20), atol=F32)
    np.testing.assert_allclose(d.attitude.v, [[0.1, 0.2, 0.3]] * 20, atol=F32)
    np.testing.assert_array_equal(d.motors.v[0], [0, 127, 255, 127, 127])


def test_damaged_log_still_makes_a_report_and_says_where(known, tmp_path, capsys):
    records, offsets, offset = [], [], 0
    for _, m in TlogReader(known):
        records.append(bytes(m.get_msgbuf()))
        offsets.append(offset)
        offset += 8 + len(records[-1])
    k = next(i for i in range(len(records) // 2, len(records)) if len(records[i]) > 24)
    data = bytearray(known.read_bytes())
    data[offsets[k] + 18 : offsets[k] + 24] = b"\xaa" * 6  # in the payload: bad CRC
    data = data[:-5]  # and the last record cut short
    bad = tmp_path / "damaged.tlog"
    bad.write_bytes(bytes(data))
    out_html = tmp_path / "damaged.html"
    assert main(["report", str(bad), "-o", str(out_html)]) == 0
    out = capsys.readouterr().out
    assert f"byte {offsets[k]}:" in out and f"byte {offsets[-1]}:" in out, out
    page = out_html.read_text()
    assert f"byte {offsets[k]}:" in page
    d = dive_data.extract(bad)
    assert len(d.depth) >= 99 and d.texts  # the rest of the dive is all there


@pytest.mark.parametrize("make, words", [
    (None, "no such file"),
    (b"", "no valid MAVLink record"),
    (bytes(range(256)) * 40, "no valid MAVLink record"),
])
def test_bad_logs_are_one_line_and_exit_2(tmp_path, capsys, make, words):
    log = tmp_path / "bad.tlog"
    if make is not None:
        log.write_bytes(make)
    assert main(["report", str(log)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err, err


def test_unknown_output_format_is_refused(known, tmp_path, capsys):
    assert main(["report", str(known), "-o", str(tmp_path / "dive.docx")]) == 2
    assert "must end in one of" in capsys.readouterr().err
