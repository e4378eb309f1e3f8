/* Rig wire protocol, version 1 (ccpp_cosim/hw/PROTOCOL.md): COBS framing, CRC-16/CCITT-FALSE,
 * message payloads. Plain C99, no allocation, no Arduino dependency: the same file is compiled by
 * the sketch and by the host test harness (firmware/test/vector_check.c). */
#ifndef RIG_PROTOCOL_H
#define RIG_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#include "rig_limits.h"

#ifdef __cplusplus
extern "C" {
#endif

#define RIG_PROTOCOL_VERSION 1
#define RIG_MAX_FRAME (RIG_HEADER_SIZE + RIG_PAYLOAD_BYTES_MAX + 2) /* 250: before COBS */
#define RIG_MAX_WIRE (RIG_MAX_FRAME + RIG_MAX_FRAME / 254 + 2)
#define RIG_HEADER_SIZE 5

enum rig_msg_type {
    RIG_HELLO = 0x01, RIG_ARM = 0x02, RIG_SAFE = 0x03, RIG_CLEAR_FAULT = 0x04,
    RIG_COMMAND = 0x05, RIG_HEARTBEAT = 0x06, RIG_GET_COUNTERS = 0x07,
    RIG_IDENTITY = 0x81, RIG_STATUS = 0x82, RIG_TELEMETRY = 0x83, RIG_NACK = 0x84,
    RIG_COUNTERS = 0x85
};

enum rig_state { RIG_IDLE = 0, RIG_ARMED = 1, RIG_RUNNING = 2, RIG_FAULT = 3 };

enum rig_nack_code {
    RIG_BAD_STATE = 1, RIG_BAD_VALUE = 2, RIG_UNKNOWN_TYPE = 3, RIG_BAD_VERSION = 4,
    RIG_BAD_LENGTH = 5
};

enum rig_fault_flag {
    RIG_F_WATCHDOG = 0x0001, RIG_F_BAD_COMMAND = 0x0002, RIG_F_HALL_STALL = 0x0004,
    RIG_F_POT_RANGE = 0x0008, RIG_F_ESTOP = 0x0010, RIG_F_SUPPLY = 0x0020
};

#define RIG_COMMAND_SIZE 27
#define RIG_TELEMETRY_SIZE 17
#define RIG_STATUS_SIZE 7
#define RIG_NACK_SIZE 5
#define RIG_HELLO_SIZE 3
#define RIG_COUNTERS_SIZE 32

typedef struct {
    uint8_t type;
    uint16_t seq;
    uint16_t ack;
    const uint8_t *payload;    /* points into the decode buffer */
    size_t payload_len;
} rig_frame;

typedef struct {
    uint16_t v_ref_mv;          /* 1 mV per count (limits table) */
    uint8_t enable;
    int8_t direction;           /* +1 / -1 */
    uint32_t pulse_rate_mpps[3];/* 0.001 pulse/s per count */
    int8_t direction_j[3];      /* +1 / -1 / 0 */
    uint32_t step;              /* host step index; a repeat is a retry */
    uint32_t dt_us;             /* host communication step */
} rig_command;

typedef struct {                /* the rig's end of the link since boot (COUNTERS) */
    uint32_t frames_received, crc_errors, framing_errors, gaps, duplicates, late;
    uint32_t frames_sent, tx_dropped;
} rig_counters;

typedef struct {
    uint8_t state;
    uint16_t faults;
    uint32_t time_us;
    int32_t hall_centi_rpm;     /* 0.01 rpm per count */
    uint16_t v_pot_mv[3];       /* 1 mV per count */
} rig_telemetry;

uint16_t rig_crc16(const uint8_t *data, size_t n);
size_t rig_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
/* Returns the decoded length, or -1 on a zero byte or a code past the end. */
int rig_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap);

/* Header + payload + CRC into raw (returns its length, 0 if too long). */
size_t rig_frame_pack(uint8_t type, uint16_t seq, uint16_t ack, const uint8_t *payload,
                      size_t n, uint8_t *raw);
/* The bytes on the wire, delimiter included (returns the length, 0 if too long). */
size_t rig_frame_encode(uint8_t type, uint16_t seq, uint16_t ack, const uint8_t *payload,
                        size_t n, uint8_t *wire);
/* One COBS chunk without its delimiter -> frame. 0 ok, -1 COBS, -2 too short, -3 CRC. */
int rig_frame_decode(const uint8_t *enc, size_t n, uint8_t *buf, size_t cap, rig_frame *f);

int rig_command_unpack(const uint8_t *p, size_t n, rig_command *c);     /* 0 ok, -1 length */
int rig_command_valid(const rig_command *c);       /* 1 if every value is in the limits table */
int rig_hello_unpack(const uint8_t *p, size_t n, uint8_t *version, uint16_t *watchdog_ms);
int rig_watchdog_valid(uint16_t watchdog_ms);      /* 1 if in the limits table's range */
size_t rig_telemetry_pack(const rig_telemetry *t, uint8_t *p);
size_t rig_counters_pack(const rig_counters *c, uint8_t *p);
size_t rig_status_pack(uint8_t state, uint16_t faults, uint32_t time_us, uint8_t *p);
size_t rig_nack_pack(uint8_t request, uint8_t code, uint8_t state, uint16_t faults, uint8_t *p);
size_t rig_identity_pack(uint8_t state, uint8_t capabilities, uint32_t serial,
                         const char *rig_id, const char *firmware, uint8_t *p);

/* Byte-stream receiver: feed bytes, get a complete COBS chunk at each 0x00. */
typedef struct {
    uint8_t buf[RIG_MAX_WIRE];
    size_t len;
    uint8_t overflow;
} rig_rx;

void rig_rx_reset(rig_rx *rx);
/* Returns the chunk length (> 0) when byte b completes one; 0 otherwise. -1: overlong, dropped. */
int rig_rx_feed(rig_rx *rx, uint8_t b);

#ifdef __cplusplus
}
#endif
#endif
