<?xml version="1.0"?>
<!--
  The ROV dialect: the single source of truth for every message this stack sends.
  Python bindings (rovlink.protocol) and the firmware's C headers (firmware/Makefile)
  are both generated from this file by pymavlink's mavgen.

  Common messages are used where their meaning fits:
    board -> autopilot : HEARTBEAT (1 Hz), RAW_IMU (closes each board frame), ROV_BOARD_ANALOG,
                         ROV_BOARD_STATUS
    autopilot -> board : ROV_MOTOR_COMMAND (one per board frame; any valid frame feeds the watchdog,
                         a motor command only with a matching check)
  RAW_IMU carries raw sensor counts in the body frame (x forward, y starboard, z down):
    xacc..zacc  MPU-6000 accelerometer, +-4 g range, 8192 LSB/g; specific force, so a level
                vehicle at rest reads z = -8192 (a real accelerometer's sign)
    xgyro..zgyro MPU-6000 gyro, +-500 deg/s range, 65.5 LSB/(deg/s)
    xmag..zmag  HMC5883L, gain 1.3 Ga, 1090 LSB/gauss = 10.9 LSB/uT
    temperature MPU-6000 die temperature, cdegC
  The scales above are the defaults; the estimator reads them from the parameter registry.
  Message ids 46000-46099 are unused by every dialect pymavlink ships (a test checks this).
  The compass calibration's commands and MAG_CAL_PROGRESS are ArduPilot's (ardupilotmega.xml,
  which this dialect does not include), defined here field for field as there, so MAVProxy and
  QGroundControl read them as from ArduPilot (a test compares their CRCs).
-->
<mavlink>
  <include>common.xml</include>
  <version>4</version>
  <dialect>46</dialect>
  <enums>
    <enum name="ROV_CUSTOM_MODE">
      <description>HEARTBEAT.custom_mode of the ROV autopilot: ArduSub's numbers for the modes we share, so stock tools (pymavlink, MAVProxy, QGroundControl) name them right. Dialect version 3 and older numbered them MANUAL 0, STABILIZE_DEC 1, STABILIZE_LQ 2, SURFACE 3 (rovlink.protocol.mode_name reads both). A mode whose description begins "Holding mode:" has a controller hold the attitude: it needs a healthy estimate to be entered, and tools name the controller flying it with the mode ("ALT_HOLD LQ"; rovlink.protocol.HOLDING_MODES).</description>
      <entry value="0" name="ROV_MODE_STABILIZE"><description>Holding mode: attitude (pitch, heading) held by the decentralized controller; the pilot drives heave and translation. Needs CTL_TYPE=0.</description></entry>
      <entry value="2" name="ROV_MODE_ALT_HOLD"><description>Holding mode: depth and attitude held by the controller CTL_TYPE chooses (0 decentralized PID, 1 LQ); the sticks move the references.</description></entry>
      <entry value="9" name="ROV_MODE_SURFACE"><description>Emergency: stop translating, level, rise to the surface.</description></entry>
      <entry value="19" name="ROV_MODE_MANUAL"><description>Every motor driven from the operator's commands.</description></entry>
    </enum>
    <enum name="ROV_CONTROLLER">
      <description>Which controller flies the vehicle now (ROV_STATUS.controller).</description>
      <entry value="0" name="ROV_CONTROLLER_MANUAL"><description>None: the operator's commands are mixed straight onto the motors (or disarmed).</description></entry>
      <entry value="1" name="ROV_CONTROLLER_PID"><description>The decentralized PID controller.</description></entry>
      <entry value="2" name="ROV_CONTROLLER_LQ"><description>The LQ controller on exact linearization of the Fossen model.</description></entry>
      <entry value="3" name="ROV_CONTROLLER_SURFACE"><description>The surfacing controller.</description></entry>
    </enum>
    <enum name="ROV_RELAY" bitmask="true">
      <description>Relays that power the motor drivers.</description>
      <entry value="1" name="ROV_RELAY_1"><description>Relay 1.</description></entry>
      <entry value="2" name="ROV_RELAY_2"><description>Relay 2.</description></entry>
      <entry value="4" name="ROV_RELAY_3"><description>Relay 3.</description></entry>
    </enum>
    <enum name="ROV_LAMP" bitmask="true">
      <description>Lamps.</description>
      <entry value="1" name="ROV_LAMP_1"><description>Lamp 1.</description></entry>
      <entry value="2" name="ROV_LAMP_2"><description>Lamp 2.</description></entry>
    </enum>
    <enum name="ROV_STATE_SOURCE">
      <description>Who computed an ROV_STATE.</description>
      <entry value="0" name="ROV_STATE_ESTIMATE"><description>The onboard estimator.</description></entry>
      <entry value="1" name="ROV_STATE_TRUTH"><description>The simulator's ground truth.</description></entry>
    </enum>
    <enum name="ROV_DEC_REF_FLAGS" bitmask="true">
      <description>How to read an ROV_DEC_REF.</description>
      <entry value="1" name="ROV_DEC_REF_PITCH_IS_RATE"><description>Use pitch_rate, not pitch.</description></entry>
      <entry value="2" name="ROV_DEC_REF_YAW_IS_RATE"><description>Use yaw_rate, not yaw.</description></entry>
    </enum>
    <enum name="MAV_CMD">
      <!-- ArduPilot's compass calibration commands (ardupilotmega.xml), as there. -->
      <entry value="42424" name="MAV_CMD_DO_START_MAG_CAL" hasLocation="false" isDestination="false">
        <description>Initiate a magnetometer calibration.</description>
        <param index="1" label="Magnetometers Bitmask" minValue="0" maxValue="255" increment="1">Bitmask of magnetometers to calibrate. Use 0 to calibrate all sensors that can be started (sensors may not start if disabled, unhealthy, etc.). The command will NACK if calibration does not start for a sensor explicitly specified by the bitmask.</param>
        <param index="2" label="Retry on Failure" minValue="0" maxValue="1" increment="1">Automatically retry on failure (0=no retry, 1=retry).</param>
        <param index="3" label="Autosave" minValue="0" maxValue="1" increment="1">Save without user input (0=require input, 1=autosave).</param>
        <param index="4" label="Delay" units="s">Delay.</param>
        <param index="5" label="Autoreboot" minValue="0" maxValue="1" increment="1">Autoreboot (0=user reboot, 1=autoreboot).</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="42425" name="MAV_CMD_DO_ACCEPT_MAG_CAL" hasLocation="false" isDestination="false">
        <description>Accept a magnetometer calibration.</description>
        <param index="1" label="Magnetometers Bitmask" minValue="0" maxValue="255" increment="1">Bitmask of magnetometers that calibration is accepted (0 means all).</param>
        <param index="2">Empty.</param>
        <param index="3">Empty.</param>
        <param index="4">Empty.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
      <entry value="42426" name="MAV_CMD_DO_CANCEL_MAG_CAL" hasLocation="false" isDestination="false">
        <description>Cancel a running magnetometer calibration.</description>
        <param index="1" label="Magnetometers Bitmask" minValue="0" maxValue="255" increment="1">Bitmask of magnetometers to cancel a running calibration (0 means all).</param>
        <param index="2">Empty.</param>
        <param index="3">Empty.</param>
        <param index="4">Empty.</param>
        <param index="5">Empty.</param>
        <param index="6">Empty.</param>
        <param index="7">Empty.</param>
      </entry>
    </enum>
    <enum name="ROV_CHANGE_KIND">
      <description>What an ROV_CHANGE record says changed.</description>
      <entry value="0" name="ROV_CHANGE_START"><description>The node started writing change records: value is the number of PARAM records that follow at once, every parameter's value at the start.</description></entry>
      <entry value="1" name="ROV_CHANGE_PARAM"><description>A parameter took a new value, whatever the path (PARAM_SET, a calibration's result, a compass calibration accepted, a tool): param_id and value.</description></entry>
      <entry value="2" name="ROV_CHANGE_LEVEL_START"><description>A level calibration started (MAV_CMD_PREFLIGHT_CALIBRATION param5 = 2): the estimator averages the next value accelerometer samples at rest.</description></entry>
      <entry value="3" name="ROV_CHANGE_SURFACE_START"><description>A pressure calibration started (MAV_CMD_PREFLIGHT_CALIBRATION param3 = 1): the estimator averages the next value frames of pressure.</description></entry>
      <entry value="4" name="ROV_CHANGE_LEVEL_RESULT"><description>The estimator finished a level calibration in this frame: param_id and the value it found (NaN: refused, the old value stays). Its PARAM record follows when the node set it.</description></entry>
      <entry value="5" name="ROV_CHANGE_SURFACE_RESULT"><description>The estimator finished a pressure calibration in this frame, as ROV_CHANGE_LEVEL_RESULT.</description></entry>
      <entry value="6" name="ROV_CHANGE_MAG_CAL_ACCEPTED"><description>A compass calibration was accepted (MAV_CMD_DO_ACCEPT_MAG_CAL, or autosaved): value is the fit's RMS residual in uT; the PARAM records of EKF_MAG_HX, HY and HZ follow.</description></entry>
    </enum>
    <enum name="ROV_FAILSAFE" bitmask="true">
      <description>Failsafes that are active now (ROV_STATUS.failsafes). Each entry's description begins with the failsafe's name up to its first colon: the words the vehicle says it in ("FAILSAFE GCS lost", "GCS lost cleared") and stations show it by (rovlink.protocol.FAILSAFE_NAMES).</description>
      <entry value="1" name="ROV_FS_GCS_LOST"><description>GCS lost: no heartbeat of the GCS SYSID_MYGCS names within FS_GCS_TIMEOUT.</description></entry>
      <entry value="2" name="ROV_FS_PILOT_LOST"><description>pilot input lost: armed in MANUAL or STABILIZE, no MANUAL_CONTROL within FS_PILOT_TIMEOUT.</description></entry>
      <entry value="4" name="ROV_FS_LEAK"><description>LEAK: the leak sensor reads wet.</description></entry>
      <entry value="8" name="ROV_FS_BATT_LOW"><description>battery low: lowest pack below BATT_LOW_VOLT.</description></entry>
      <entry value="16" name="ROV_FS_BATT_CRIT"><description>battery critical: lowest pack below BATT_CRT_VOLT.</description></entry>
      <entry value="32" name="ROV_FS_EST_UNHEALTHY"><description>estimator unhealthy: the estimator reports itself unhealthy.</description></entry>
      <entry value="64" name="ROV_FS_BOARD_SILENT"><description>board silent: no board frames within FS_BOARD_TIMEOUT.</description></entry>
    </enum>
    <enum name="ROV_STATION_EVENT_KIND">
      <description>What a ROV_STATION_EVENT records.</description>
      <entry value="1" name="ROV_STATION_STALL"><description>The station itself stood still (its process stopped or starved) for value seconds, until the record's time: a silence of the vehicle over that time was the station's. text is what the station said of it ("it stood still for 3.0 s"), empty when it said nothing (its own first paint at start-up).</description></entry>
      <entry value="2" name="ROV_STATION_ALARM"><description>The station raised an alarm of its own (not the vehicle's: "GAMEPAD UNPLUGGED"); text says it.</description></entry>
      <entry value="3" name="ROV_STATION_ACK"><description>The operator acknowledged an alarm; text says which and how.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="191" name="MAG_CAL_PROGRESS">
      <!-- ArduPilot's (ardupilotmega.xml), as there: compass calibration progress. -->
      <description>Reports progress of compass calibration.</description>
      <field type="uint8_t" name="compass_id" instance="true">Compass being calibrated.</field>
      <field type="uint8_t" name="cal_mask">Bitmask of compasses being calibrated.</field>
      <field type="uint8_t" name="cal_status" enum="MAG_CAL_STATUS">Calibration Status.</field>
      <field type="uint8_t" name="attempt">Attempt number.</field>
      <field type="uint8_t" name="completion_pct" units="%">Completion percentage.</field>
      <field type="uint8_t[10]" name="completion_mask">Bitmask of sphere sections (see http://en.wikipedia.org/wiki/Geodesic_grid).</field>
      <field type="float" name="direction_x">Body frame direction vector for display.</field>
      <field type="float" name="direction_y">Body frame direction vector for display.</field>
      <field type="float" name="direction_z">Body frame direction vector for display.</field>
    </message>
    <message id="46000" name="ROV_MOTOR_COMMAND">
      <description>Autopilot to board: one per board frame. Any valid frame from the onboard PC feeds the board's 20-loop watchdog; a motor command only when its check matches.</description>
      <field type="uint16_t" name="seq">Command sequence number, wraps at 65535.</field>
      <field type="uint8_t[5]" name="code">Motor codes 0-255, 127 = stop, order: main T, lateral fore yf, lateral aft yr, vertical fore zf, vertical aft zr.</field>
      <field type="uint8_t" name="relays" enum="ROV_RELAY" display="bitmask">Relay bits, 1 = on.</field>
      <field type="uint8_t" name="lamps" enum="ROV_LAMP" display="bitmask">Lamp bits, 1 = on.</field>
      <extensions/>
      <field type="uint32_t" name="check">CRC-32 (IEEE 802.3, as zlib.crc32) of the 9 payload bytes before it (seq, code, relays, lamps in wire order). The board acts on a command, and lets it feed the watchdog, only when it matches: corrupted traffic that passes the frame's CRC-16 by chance then moves no motor (docs/link.md).</field>
    </message>
    <message id="46001" name="ROV_BOARD_ANALOG">
      <description>Board to autopilot: the analog channels as 10-bit ADC counts (5 V reference), sent just before the RAW_IMU of the same frame.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time since boot.</field>
      <field type="uint16_t[2]" name="pressure">Pressure sensors: 0 = main (aft), 1 = bow; 0.5 V at 0 kPa to 4.5 V at 250 kPa absolute.</field>
      <field type="uint16_t" name="leak">Leak sensor voltage.</field>
      <field type="uint16_t[6]" name="battery">The six 24 V pack voltages through their dividers.</field>
      <extensions/>
      <field type="uint32_t" name="check">CRC-32 (IEEE 802.3, as zlib.crc32) of this message's 26 payload bytes before it, then the 29 payload bytes of the RAW_IMU that closes the frame (time_usec, xacc..zmag, id, temperature in wire order). The autopilot steps a frame only when it matches: corrupted traffic that passes the CRC-16 by chance then feeds the estimator nothing (docs/link.md).</field>
    </message>
    <message id="46002" name="ROV_BOARD_STATUS">
      <description>Board to autopilot: what the board is doing, at 10 Hz and at every watchdog change.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time since boot.</field>
      <field type="uint32_t" name="loop_count">Main-loop iterations since boot.</field>
      <field type="uint32_t" name="cmd_received">Valid motor commands received.</field>
      <field type="uint32_t" name="cmd_dropped">Frames refused: bad CRC, wrong length, unknown id or out-of-range values.</field>
      <field type="uint16_t" name="last_seq">Sequence number of the last applied motor command.</field>
      <field type="uint16_t" name="loop_hz" units="Hz">Main-loop rate.</field>
      <field type="uint8_t[5]" name="code">Motor codes being applied now (127 = stop).</field>
      <field type="uint8_t" name="relays" enum="ROV_RELAY" display="bitmask">Relay outputs now.</field>
      <field type="uint8_t" name="lamps" enum="ROV_LAMP" display="bitmask">Lamp outputs now.</field>
      <field type="uint8_t" name="watchdog_tripped">1 while the watchdog holds everything off.</field>
      <extensions/>
      <field type="uint32_t" name="check">CRC-32 (IEEE 802.3, as zlib.crc32) of the 32 payload bytes before it. The autopilot takes a status only when it matches (docs/link.md).</field>
    </message>
    <message id="46003" name="ROV_STATE">
      <description>Vehicle state: one schema for the estimate and for the simulator's ground truth, so they compare directly. Fields an estimator does not estimate are NaN.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time of the frame this state belongs to.</field>
      <field type="uint8_t" name="source" enum="ROV_STATE_SOURCE">Estimate or truth.</field>
      <field type="float[4]" name="q">Attitude quaternion (w, x, y, z), rotates body vectors into NED.</field>
      <field type="float[3]" name="rates" units="rad/s">Body angular rates p, q, r.</field>
      <field type="float[3]" name="pos_ned" units="m">Position north, east, down (down = depth).</field>
      <field type="float[3]" name="vel_ned" units="m/s">Velocity in NED.</field>
      <field type="float[3]" name="vel_body" units="m/s">Velocity in the body frame u, v, w.</field>
    </message>
    <message id="46004" name="ROV_DEC_REF">
      <description>References for the decentralized controller (the original's decRef). Sent by a GCS, reported back by the autopilot.</description>
      <field type="uint8_t" name="target_system">System id.</field>
      <field type="uint8_t" name="target_component">Component id.</field>
      <field type="uint8_t" name="flags" enum="ROV_DEC_REF_FLAGS" display="bitmask">Which of the angle or rate fields apply.</field>
      <field type="float" name="pitch" units="rad">Pitch reference.</field>
      <field type="float" name="yaw" units="rad">Yaw reference.</field>
      <field type="float" name="pitch_rate" units="rad/s">Pitch-rate reference.</field>
      <field type="float" name="yaw_rate" units="rad/s">Yaw-rate reference.</field>
      <field type="float" name="n_dot" units="m/s">North speed command (feed-forward, surge).</field>
      <field type="float" name="e_dot" units="m/s">East speed command (feed-forward, sway).</field>
      <field type="float" name="d_dot" units="m/s">Down speed command.</field>
      <field type="float" name="depth" units="m">Depth reference.</field>
    </message>
    <message id="46005" name="ROV_LQ_REF">
      <description>References for the LQ controller (the original's LQRef). Sent by a GCS, reported back by the autopilot.</description>
      <field type="uint8_t" name="target_system">System id.</field>
      <field type="uint8_t" name="target_component">Component id.</field>
      <field type="float" name="n" units="m">North position reference (not estimated onboard; drifts).</field>
      <field type="float" name="e" units="m">East position reference (not estimated onboard; drifts).</field>
      <field type="float" name="d" units="m">Depth reference.</field>
      <field type="float" name="theta" units="rad">Pitch reference.</field>
      <field type="float" name="psi" units="rad">Yaw reference.</field>
      <field type="float" name="u" units="m/s">Surge speed feed-forward.</field>
      <field type="float" name="v" units="m/s">Sway speed feed-forward.</field>
    </message>
    <message id="46006" name="ROV_SIM_FAULT">
      <description>To the SITL's truth channel (rov sitl --truth): start or clear an injected fault (names, units and index ranges as in sitl/faults.py). The SITL answers every one with a STATUSTEXT on the same channel: INFO "injected NAME ..." or "cleared NAME", or WARNING with why it refused (nothing is injected then).</description>
      <field type="char[16]" name="fault">Fault name, one of the table in sitl/faults.py (rov sitl-fault --list); a longer name is sent cut at 16 characters, which are unique among the names; "all" with a negative duration clears every fault.</field>
      <field type="uint8_t" name="index">Channel, motor or pack index (from 0) where the fault has one, else 0.</field>
      <field type="float" name="value">Strength, in the fault's unit (buoyancy: N added to B; current: speed, m/s).</field>
      <field type="float" name="duration" units="s">How long; 0 = until cleared, negative = clear now.</field>
      <extensions/>
      <field type="float" name="direction" units="deg">current, kidnap: the direction the water flows or the vehicle is carried towards, clockwise from north; shock: the push's direction in the body's x-y plane, 0 forward, 90 starboard (0 from senders older than this field).</field>
    </message>
    <message id="46007" name="ROV_STATUS">
      <description>Autopilot to GCS: mode, arming, failsafes, leak and estimator health, at 2 Hz and on every change.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time.</field>
      <field type="uint8_t" name="mode" enum="ROV_CUSTOM_MODE">Current mode (as HEARTBEAT.custom_mode).</field>
      <field type="uint8_t" name="armed">1 while armed.</field>
      <field type="uint16_t" name="failsafes" enum="ROV_FAILSAFE" display="bitmask">Active failsafes.</field>
      <field type="uint8_t" name="leak">1 while the leak sensor reads wet.</field>
      <field type="uint8_t" name="saturated">1 when the last allocation had to scale a demand down.</field>
      <field type="uint32_t" name="mag_rejected">Magnetometer samples the estimator's gate rejected.</field>
      <field type="uint32_t" name="acc_rejected">Accelerometer samples the estimator's gate rejected.</field>
      <field type="uint32_t" name="gcs_refused">GCS frames refused (bad CRC, bad signature, unknown id).</field>
      <field type="float" name="battery_v" units="V">Lowest pack voltage.</field>
      <extensions/>
      <field type="uint8_t" name="relays" enum="ROV_RELAY" display="bitmask">Relay outputs as the board last reported them (ROV_BOARD_STATUS).</field>
      <field type="uint8_t" name="lamps" enum="ROV_LAMP" display="bitmask">Lamp outputs as the board last reported them.</field>
      <field type="uint8_t" name="board_state">0 no board status yet, 1 running, 2 its watchdog holds everything off.</field>
      <field type="uint8_t" name="controller" enum="ROV_CONTROLLER">The controller flying now (dialect version 4; absent, read as 0, in older logs).</field>
      <field type="uint32_t" name="mode_since_ms" units="ms">Board time when the current mode was entered (0 in older logs).</field>
      <field type="char[40]" name="mode_reason">Why the vehicle is in its current mode, latched until the mode changes: "by GCS", "FAILSAFE GCS lost", "by joystick", ... (empty in older logs).</field>
      <field type="uint16_t" name="thrusters">What thruster health judged each motor since arming, two bits a motor from bit 0 in the order T, yf, yr, zf, zr: 0 nothing wrong seen, 1 weak, 2 dead, 3 reversed (wired backwards: check MOTn_DIRECTION). 0 in older logs.</field>
    </message>
    <message id="46008" name="ROV_MOTOR_MANUAL">
      <description>GCS to autopilot: per-motor commands for manual mode (the GCS's sliders). Holds for FS_PILOT_TIMEOUT.</description>
      <field type="uint8_t" name="target_system">System id.</field>
      <field type="uint8_t" name="target_component">Component id.</field>
      <field type="float[5]" name="thrust">Thrust fraction per motor, -1..1 (T, yf, yr, zf, zr).</field>
    </message>
    <message id="46009" name="ROV_SIM_POWER">
      <description>Simulator only, on its truth channel beside ROV_STATE (source TRUTH) and in lockstep tlogs: the electrical power the simulated thrusters draw, so that log tools (rov report) can give the energy they use. No vehicle sends it.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time of the frame the currents belong to.</field>
      <field type="float[5]" name="motor_current" units="A">Current each motor drew over the frame: T, yf, yr, zf, zr.</field>
      <field type="float" name="bus_voltage" units="V">Motor bus voltage the currents were drawn at.</field>
    </message>
    <message id="46010" name="ROV_CHANGE">
      <description>Onboard tlog only, never sent on a link: what changed in the estimator's inputs besides the board frames (a parameter, a calibration), in the order the node made the changes relative to the board frames, so that rov reestimate replays them where they took effect. Stations learn the same facts from PARAM_VALUE, COMMAND_ACK, MAG_CAL_REPORT and STATUSTEXT.</description>
      <field type="uint64_t" name="time_usec" units="us">Board time (RAW_IMU.time_usec) of the last frame the node had stepped when the change was made; the change acts from the next frame on. 0: before the first frame.</field>
      <field type="double" name="value">The new value, in the parameter's unit, exactly as the node holds it (a double: a calibration's value is no float32); what else it means is the kind's (ROV_CHANGE_KIND).</field>
      <field type="uint32_t" name="seq">Records written since the node started, the START record being 0: a gap is a lost record.</field>
      <field type="uint8_t" name="kind" enum="ROV_CHANGE_KIND">What changed.</field>
      <field type="char[16]" name="param_id">The parameter's name (PARAM and the RESULTs), else empty.</field>
    </message>
    <message id="46011" name="ROV_STATION_EVENT">
      <description>Ground station only, in its own tlog and never sent on a link: what the station itself did or found, which its telemetry cannot show (it stood still, an alarm of its own, an acknowledgement), so a playback can tell it and keep a silence of the station's from being a lost link. Written with the station's own system id; stock tools (pymavlink's default dialect, MAVProxy) do not know the id and skip it.</description>
      <field type="uint8_t" name="kind" enum="ROV_STATION_EVENT_KIND">What happened.</field>
      <field type="uint8_t" name="target_system">The vehicle it concerns; 0 for every vehicle.</field>
      <field type="float" name="value" units="s">ROV_STATION_STALL: how long the station stood still; else 0.</field>
      <field type="char[50]" name="text">What the station said (as in its status log), else empty.</field>
    </message>
  </messages>
</mavlink>
