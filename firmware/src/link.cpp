/*
 * link.cpp - MAVLink in and out on UART0.
 */
#include <Arduino.h>
#include <avr/pgmspace.h>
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
 * 9 bytes cost about 0.1 ms here, 1 % of a loop, and no table in flash. */
static uint32_t crc32_ieee(const uint8_t *p, uint8_t n)
{
    uint32_t crc = 0xFFFFFFFFUL;
    while (n--) {
        crc ^= *p++;
        for (uint8_t k = 0; k < 8; k++)
            crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1)));
    }
    return ~crc;
}

/* ROV_MOTOR_COMMAND's check covers its first 9 payload bytes (seq, code[5], relays, lamps in
 * wire order), the bytes as they arrived (the parser has zero-filled a truncated tail). */
#define MOTOR_COMMAND_CHECKED_BYTES 9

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
    if (due.status) {
        mavlink_msg_rov_board_status_pack_chan(
            BOARD_SYSID, BOARD_COMPID, chan, &tx_msg, time_usec, b->loop_count,
            b->cmd_received, b->cmd_dropped, b->last_seq, LOOP_HZ, b->out.code, b->out.relays,
            b->out.lamps, b->tripped ? 1 : 0);
        send_tx_msg();
    }
    mavlink_msg_rov_board_analog_pack_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg,
                                           time_usec, s->pressure, s->leak, s->battery);
    send_tx_msg();
    mavlink_msg_raw_imu_pack_chan(BOARD_SYSID, BOARD_COMPID, chan, &tx_msg, time_usec,
                                  s->acc[0], s->acc[1], s->acc[2], s->gyro[0], s->gyro[1],
                                  s->gyro[2], s->mag[0], s->mag[1], s->mag[2], 0,
                                  s->temperature_cdeg);
    send_tx_msg();
}
