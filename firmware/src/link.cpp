/*
 * link.cpp - MAVLink in and out on UART0.
 */
#include <Arduino.h>
#include <avr/pgmspace.h>
#include <stddef.h>
#include "mavlink_glue.h"
#include "link.h"

uint32_t link_tx_skipped;

/* Parser state and the frame being received (parsed in place, never copied). */
static mavlink_message_t rx_msg;
static mavlink_status_t rx_status;

/* ---- the message table, in flash --------------------------------------------------------
 * The parser needs each message's CRC extra byte and lengths to accept it.  Every message of
 * the dialect is known, so any valid frame from the onboard PC feeds the watchdog, as in
 * sitl/board.py. */
static const mavlink_msg_entry_t msg_table[] PROGMEM = MAVLINK_MESSAGE_CRCS;
#define MSG_TABLE_LEN (sizeof msg_table / sizeof msg_table[0])

const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid)
{
    static mavlink_msg_entry_t found;  /* the parser reads it before asking again */
    uint16_t low = 0, high = MSG_TABLE_LEN;
    while (low < high) {  /* binary search: the table is sorted by msgid */
        uint16_t mid = (low + high) / 2;
        uint32_t id = pgm_read_dword(&msg_table[mid].msgid);
        if (id == msgid) {
            memcpy_P(&found, &msg_table[mid], sizeof found);
            return &found;
        }
        if (id < msgid)
            low = mid + 1;
        else
            high = mid;
    }
    return NULL;
}

void link_begin(void)
{
    Serial.begin(BOARD_BAUD);
}

/* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as Python's zlib.crc32), bit by bit:
 * about 11 us a byte here and no table in flash.  crc32_more carries the state on over more
 * bytes (start at CRC32_START); the CRC is its complement. */
#define CRC32_START 0xFFFFFFFFUL

static uint32_t crc32_more(uint32_t crc, const void *data, uint8_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    while (n--) {
        crc ^= *p++;
        for (uint8_t k = 0; k < 8; k++)
            crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1)));
    }
    return crc;
}

static uint32_t crc32_ieee(const void *data, uint8_t n)
{
    return ~crc32_more(CRC32_START, data, n);
}

/* ROV_MOTOR_COMMAND's check covers its first 9 payload bytes (seq, code[5], relays, lamps in
 * wire order), the bytes as they arrived (the parser has zero-filled a truncated tail). */
#define MOTOR_COMMAND_CHECKED_BYTES 9
/* What the board's own checks cover (rovlink.protocol.board_frame_check, board_status_check):
 * ROV_BOARD_ANALOG's 26 base bytes, RAW_IMU's 29 (with its two extensions) and
 * ROV_BOARD_STATUS's 32 base bytes. */
#define ANALOG_CHECKED_BYTES 26
#define IMU_CHECKED_BYTES 29
#define STATUS_CHECKED_BYTES 32
/* The build fails if the generated structs ever lay these out otherwise. */
typedef char analog_check_follows_its_bytes[
    offsetof(mavlink_rov_board_analog_t, check) == ANALOG_CHECKED_BYTES ? 1 : -1];
typedef char status_check_follows_its_bytes[
    offsetof(mavlink_rov_board_status_t, check) == STATUS_CHECKED_BYTES ? 1 : -1];
typedef char imu_is_its_bytes[sizeof(mavlink_raw_imu_t) == IMU_CHECKED_BYTES ? 1 : -1];

static void handle_frame(struct Board *b, const mavlink_message_t *msg)
{
    /* A payload longer than its message is damage that passed the CRC-16 by chance (a changed
     * length byte swallowed what followed): refused, as MAVLINK_CHECK_MESSAGE_LENGTH would,
     * and as the Python parsers do (rovlink.fastcodec.too_long). */
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msg->msgid);
    if (e == NULL || msg->len > e->max_msg_len) {
        board_bad_frame(b);
        return;
    }
    if (msg->msgid == MAVLINK_MSG_ID_ROV_MOTOR_COMMAND) {
        mavlink_rov_motor_command_t cmd;
        mavlink_msg_rov_motor_command_decode(msg, &cmd);
        if (cmd.check != crc32_ieee((const uint8_t *)_MAV_PAYLOAD(msg),
                                    MOTOR_COMMAND_CHECKED_BYTES)) {
            board_bad_frame(b);  /* damage: neither applied nor a sign of life */
            return;
        }
        board_heard(b);
        board_command(b, cmd.seq, cmd.code, cmd.relays, cmd.lamps);
        return;
    }
    board_heard(b);
}

void link_receive(struct Board *b)
{
    for (uint16_t n = 0; n < RX_BYTES_PER_LOOP; n++) {
        int c = Serial.read();
        if (c < 0)
            break;
        mavlink_status_t report;
        uint8_t r = mavlink_frame_char_buffer(&rx_msg, &rx_status, (uint8_t)c, NULL, &report);
        if (r == MAVLINK_FRAMING_OK)
            handle_frame(b, &rx_msg);
        else if (r == MAVLINK_FRAMING_BAD_CRC || r == MAVLINK_FRAMING_BAD_SIGNATURE)
            board_bad_frame(b);
        else if (report.packet_rx_drop_count)  /* a start byte with undefined flags */
            board_bad_frame(b);
    }
}

/* ---- sending ---------------------------------------------------------------------------- */

static mavlink_message_t tx_msg;
static uint8_t tx_buf[MAVLINK_MAX_PACKET_LEN];

static void send_tx_msg(void)
{
    uint16_t len = mavlink_msg_to_send_buffer(tx_buf, &tx_msg);
    if ((uint16_t)Serial.availableForWrite() < len) {
        link_tx_skipped++;
        return;
    }
    Serial.write(tx_buf, len);
}

void link_send(struct Board *b, uint64_t time_usec, const struct SensorSample *s)
{
    const uint8_t chan = MAVLINK_COMM_0;
    struct FramesDue due = board_start_send(b);
    if (due.heartbeat) {
        mavlink_msg_heartbeat_pack_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg,
                                        MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID,
                                        0, 0, MAV_STATE_ACTIVE);
        send_tx_msg();
    }
    /* Each check is the CRC-32 of the message's fields before it as they go on the wire: the
     * generated structs hold them in wire order, and this CPU is little-endian, as MAVLink. */
    if (due.status) {
        mavlink_rov_board_status_t st;
        st.time_usec = time_usec;
        st.loop_count = b->loop_count;
        st.cmd_received = b->cmd_received;
        st.cmd_dropped = b->cmd_dropped;
        st.last_seq = b->last_seq;
        st.loop_hz = LOOP_HZ;
        memcpy(st.code, b->out.code, sizeof st.code);
        st.relays = b->out.relays;
        st.lamps = b->out.lamps;
        st.watchdog_tripped = b->tripped ? 1 : 0;
        st.check = crc32_ieee(&st, STATUS_CHECKED_BYTES);
        mavlink_msg_rov_board_status_encode_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg, &st);
        send_tx_msg();
    }
    mavlink_raw_imu_t imu;
    imu.time_usec = time_usec;
    imu.xacc = s->acc[0];
    imu.yacc = s->acc[1];
    imu.zacc = s->acc[2];
    imu.xgyro = s->gyro[0];
    imu.ygyro = s->gyro[1];
    imu.zgyro = s->gyro[2];
    imu.xmag = s->mag[0];
    imu.ymag = s->mag[1];
    imu.zmag = s->mag[2];
    imu.id = 0;
    imu.temperature = s->temperature_cdeg;
    mavlink_rov_board_analog_t analog;
    analog.time_usec = time_usec;
    memcpy(analog.pressure, s->pressure, sizeof analog.pressure);
    analog.leak = s->leak;
    memcpy(analog.battery, s->battery, sizeof analog.battery);
    /* The analog's check covers the RAW_IMU of its frame too: one check for the frame. */
    analog.check = ~crc32_more(crc32_more(CRC32_START, &analog, ANALOG_CHECKED_BYTES), &imu,
                               IMU_CHECKED_BYTES);
    mavlink_msg_rov_board_analog_encode_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg, &analog);
    send_tx_msg();
    mavlink_msg_raw_imu_encode_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg, &imu);
    send_tx_msg();
}
