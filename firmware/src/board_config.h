/*
 * board_config.h - the board's timing, limits and identity (the contract in sitl/board.py).
 */
#ifndef BOARD_CONFIG_H
#define BOARD_CONFIG_H

/* Main loop: a hardware timer ticks at this rate and every tick runs one loop. */
#define LOOP_HZ 100
#define LOOP_PERIOD_US (1000000UL / LOOP_HZ)

/* Watchdog (docs/vehicle.md, "Board firmware"): this many loops in a row without a valid
 * message from the onboard PC switch relays and lamps off and every motor to stop. */
#define WATCHDOG_LOOPS 20

#define STATUS_EVERY_LOOPS 10      /* ROV_BOARD_STATUS at 10 Hz (and at every watchdog change) */
#define HEARTBEAT_EVERY_LOOPS 100  /* HEARTBEAT at 1 Hz */

/* UART0 is the USB port (through the APM's ATmega32U2).  500 000 baud is exact at 16 MHz
 * (U2X, UBRR = 3).  115 200 baud is too slow for this protocol at 100 Hz: a loop that also
 * sends ROV_BOARD_STATUS needs 122 bytes = 10.6 ms of line time (README, "Link budget"). */
#define BOARD_BAUD 500000UL

/* At most this many received bytes are parsed per loop, so a flood of bytes costs a bounded
 * time and never stops the loop: the MAVLink parser needs about 19 us a byte on this CPU, so
 * 128 bytes cost 2.4 ms of the 10 ms period (README, "Loop budget").  That is six times what
 * a loop of normal traffic brings (one ROV_MOTOR_COMMAND = 21 bytes); what is left waits in
 * the UART's receive buffer for the next loop, and what overflows that buffer is lost, as on
 * any UART. */
#define RX_BYTES_PER_LOOP 128

/* MAVLink identity: system 1, component 158 (MAV_COMP_ID_PERIPHERAL). */
#define BOARD_SYSID 1
#define BOARD_COMPID 158

/* Command validity: bits beyond these refuse the whole command. */
#define RELAY_VALID_BITS 0x07
#define LAMP_VALID_BITS 0x03

#define MOTOR_STOP_CODE 127

#endif /* BOARD_CONFIG_H */
