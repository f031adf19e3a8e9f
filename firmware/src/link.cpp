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

/* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, as Python's zlib.crc32), a byte a step
 * from the usual 256-entry table, in flash (1 KB of the 239 KB free): bit by bit, the frame's
 * and the status's checks took a flooded loop to 9.5 ms of its 10.  Entry i is the CRC
 * register after shifting i through eight times (docs/link.md).  crc32_more carries the state
 * on over more bytes (start at CRC32_START); the CRC is its complement. */
#define CRC32_START 0xFFFFFFFFUL

static const uint32_t crc32_table[256] PROGMEM = {
    0x00000000UL, 0x77073096UL, 0xEE0E612CUL, 0x990951BAUL, 0x076DC419UL, 0x706AF48FUL,
    0xE963A535UL, 0x9E6495A3UL, 0x0EDB8832UL, 0x79DCB8A4UL, 0xE0D5E91EUL, 0x97D2D988UL,
    0x09B64C2BUL, 0x7EB17CBDUL, 0xE7B82D07UL, 0x90BF1D91UL, 0x1DB71064UL, 0x6AB020F2UL,
    0xF3B97148UL, 0x84BE41DEUL, 0x1ADAD47DUL, 0x6DDDE4EBUL, 0xF4D4B551UL, 0x83D385C7UL,
    0x136C9856UL, 0x646BA8C0UL, 0xFD62F97AUL, 0x8A65C9ECUL, 0x14015C4FUL, 0x63066CD9UL,
    0xFA0F3D63UL, 0x8D080DF5UL, 0x3B6E20C8UL, 0x4C69105EUL, 0xD56041E4UL, 0xA2677172UL,
    0x3C03E4D1UL, 0x4B04D447UL, 0xD20D85FDUL, 0xA50AB56BUL, 0x35B5A8FAUL, 0x42B2986CUL,
    0xDBBBC9D6UL, 0xACBCF940UL, 0x32D86CE3UL, 0x45DF5C75UL, 0xDCD60DCFUL, 0xABD13D59UL,
    0x26D930ACUL, 0x51DE003AUL, 0xC8D75180UL, 0xBFD06116UL, 0x21B4F4B5UL, 0x56B3C423UL,
    0xCFBA9599UL, 0xB8BDA50FUL, 0x2802B89EUL, 0x5F058808UL, 0xC60CD9B2UL, 0xB10BE924UL,
    0x2F6F7C87UL, 0x58684C11UL, 0xC1611DABUL, 0xB6662D3DUL, 0x76DC4190UL, 0x01DB7106UL,
    0x98D220BCUL, 0xEFD5102AUL, 0x71B18589UL, 0x06B6B51FUL, 0x9FBFE4A5UL, 0xE8B8D433UL,
    0x7807C9A2UL, 0x0F00F934UL, 0x9609A88EUL, 0xE10E9818UL, 0x7F6A0DBBUL, 0x086D3D2DUL,
    0x91646C97UL, 0xE6635C01UL, 0x6B6B51F4UL, 0x1C6C6162UL, 0x856530D8UL, 0xF262004EUL,
    0x6C0695EDUL, 0x1B01A57BUL, 0x8208F4C1UL, 0xF50FC457UL, 0x65B0D9C6UL, 0x12B7E950UL,
    0x8BBEB8EAUL, 0xFCB9887CUL, 0x62DD1DDFUL, 0x15DA2D49UL, 0x8CD37CF3UL, 0xFBD44C65UL,
    0x4DB26158UL, 0x3AB551CEUL, 0xA3BC0074UL, 0xD4BB30E2UL, 0x4ADFA541UL, 0x3DD895D7UL,
    0xA4D1C46DUL, 0xD3D6F4FBUL, 0x4369E96AUL, 0x346ED9FCUL, 0xAD678846UL, 0xDA60B8D0UL,
    0x44042D73UL, 0x33031DE5UL, 0xAA0A4C5FUL, 0xDD0D7CC9UL, 0x5005713CUL, 0x270241AAUL,
    0xBE0B1010UL, 0xC90C2086UL, 0x5768B525UL, 0x206F85B3UL, 0xB966D409UL, 0xCE61E49FUL,
    0x5EDEF90EUL, 0x29D9C998UL, 0xB0D09822UL, 0xC7D7A8B4UL, 0x59B33D17UL, 0x2EB40D81UL,
    0xB7BD5C3BUL, 0xC0BA6CADUL, 0xEDB88320UL, 0x9ABFB3B6UL, 0x03B6E20CUL, 0x74B1D29AUL,
    0xEAD54739UL, 0x9DD277AFUL, 0x04DB2615UL, 0x73DC1683UL, 0xE3630B12UL, 0x94643B84UL,
    0x0D6D6A3EUL, 0x7A6A5AA8UL, 0xE40ECF0BUL, 0x9309FF9DUL, 0x0A00AE27UL, 0x7D079EB1UL,
    0xF00F9344UL, 0x8708A3D2UL, 0x1E01F268UL, 0x6906C2FEUL, 0xF762575DUL, 0x806567CBUL,
    0x196C3671UL, 0x6E6B06E7UL, 0xFED41B76UL, 0x89D32BE0UL, 0x10DA7A5AUL, 0x67DD4ACCUL,
    0xF9B9DF6FUL, 0x8EBEEFF9UL, 0x17B7BE43UL, 0x60B08ED5UL, 0xD6D6A3E8UL, 0xA1D1937EUL,
    0x38D8C2C4UL, 0x4FDFF252UL, 0xD1BB67F1UL, 0xA6BC5767UL, 0x3FB506DDUL, 0x48B2364BUL,
    0xD80D2BDAUL, 0xAF0A1B4CUL, 0x36034AF6UL, 0x41047A60UL, 0xDF60EFC3UL, 0xA867DF55UL,
    0x316E8EEFUL, 0x4669BE79UL, 0xCB61B38CUL, 0xBC66831AUL, 0x256FD2A0UL, 0x5268E236UL,
    0xCC0C7795UL, 0xBB0B4703UL, 0x220216B9UL, 0x5505262FUL, 0xC5BA3BBEUL, 0xB2BD0B28UL,
    0x2BB45A92UL, 0x5CB36A04UL, 0xC2D7FFA7UL, 0xB5D0CF31UL, 0x2CD99E8BUL, 0x5BDEAE1DUL,
    0x9B64C2B0UL, 0xEC63F226UL, 0x756AA39CUL, 0x026D930AUL, 0x9C0906A9UL, 0xEB0E363FUL,
    0x72076785UL, 0x05005713UL, 0x95BF4A82UL, 0xE2B87A14UL, 0x7BB12BAEUL, 0x0CB61B38UL,
    0x92D28E9BUL, 0xE5D5BE0DUL, 0x7CDCEFB7UL, 0x0BDBDF21UL, 0x86D3D2D4UL, 0xF1D4E242UL,
    0x68DDB3F8UL, 0x1FDA836EUL, 0x81BE16CDUL, 0xF6B9265BUL, 0x6FB077E1UL, 0x18B74777UL,
    0x88085AE6UL, 0xFF0F6A70UL, 0x66063BCAUL, 0x11010B5CUL, 0x8F659EFFUL, 0xF862AE69UL,
    0x616BFFD3UL, 0x166CCF45UL, 0xA00AE278UL, 0xD70DD2EEUL, 0x4E048354UL, 0x3903B3C2UL,
    0xA7672661UL, 0xD06016F7UL, 0x4969474DUL, 0x3E6E77DBUL, 0xAED16A4AUL, 0xD9D65ADCUL,
    0x40DF0B66UL, 0x37D83BF0UL, 0xA9BCAE53UL, 0xDEBB9EC5UL, 0x47B2CF7FUL, 0x30B5FFE9UL,
    0xBDBDF21CUL, 0xCABAC28AUL, 0x53B39330UL, 0x24B4A3A6UL, 0xBAD03605UL, 0xCDD70693UL,
    0x54DE5729UL, 0x23D967BFUL, 0xB3667A2EUL, 0xC4614AB8UL, 0x5D681B02UL, 0x2A6F2B94UL,
    0xB40BBE37UL, 0xC30C8EA1UL, 0x5A05DF1BUL, 0x2D02EF8DUL};

static uint32_t crc32_more(uint32_t crc, const void *data, uint8_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    while (n--)
        crc = (crc >> 8) ^ pgm_read_dword(&crc32_table[(uint8_t)(crc ^ *p++)]);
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
