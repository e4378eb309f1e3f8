/* Rig wire protocol, version 1: see rig_protocol.h and ccpp_cosim/hw/PROTOCOL.md. */
#include "rig_protocol.h"

#include <string.h>

uint16_t rig_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < n; ++i) {
        crc ^= (uint16_t)data[i] << 8;
        for (int bit = 0; bit < 8; ++bit)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t rig_cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    int block_was_full = 0;
    for (size_t i = 0; i < n; ++i) {
        block_was_full = 0;
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
                block_was_full = 1;
            }
        }
    }
    if (block_was_full)
        return o - 1;             /* data ended with a full block: no last code byte */
    out[code_at] = code;
    return o;
}

int rig_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap)
{
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i];
        if (code == 0 || i + code > n)
            return -1;
        for (size_t k = 1; k < code; ++k) {
            if (in[i + k] == 0 || o >= cap)
                return -1;
            out[o++] = in[i + k];
        }
        i += code;
        if (code != 0xFF && i < n) {
            if (o >= cap)
                return -1;
            out[o++] = 0;
        }
    }
    return (int)o;
}

static void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

size_t rig_frame_pack(uint8_t type, uint16_t seq, uint16_t ack, const uint8_t *payload,
                      size_t n, uint8_t *raw)
{
    if (RIG_HEADER_SIZE + n + 2 > RIG_MAX_FRAME)
        return 0;
    raw[0] = type;
    put_u16(raw + 1, seq);
    put_u16(raw + 3, ack);
    if (n)
        memcpy(raw + RIG_HEADER_SIZE, payload, n);
    uint16_t crc = rig_crc16(raw, RIG_HEADER_SIZE + n);
    raw[RIG_HEADER_SIZE + n] = (uint8_t)(crc >> 8);          /* CRC big-endian */
    raw[RIG_HEADER_SIZE + n + 1] = (uint8_t)crc;
    return RIG_HEADER_SIZE + n + 2;
}

size_t rig_frame_encode(uint8_t type, uint16_t seq, uint16_t ack, const uint8_t *payload,
                        size_t n, uint8_t *wire)
{
    uint8_t raw[RIG_MAX_FRAME];
    size_t len = rig_frame_pack(type, seq, ack, payload, n, raw);
    if (len == 0)
        return 0;
    size_t out = rig_cobs_encode(raw, len, wire);
    wire[out] = 0;
    return out + 1;
}

int rig_frame_decode(const uint8_t *enc, size_t n, uint8_t *buf, size_t cap, rig_frame *f)
{
    int len = rig_cobs_decode(enc, n, buf, cap);
    if (len < 0)
        return -1;
    if (len < RIG_HEADER_SIZE + 2)
        return -2;
    uint16_t crc = (uint16_t)((buf[len - 2] << 8) | buf[len - 1]);
    if (rig_crc16(buf, (size_t)len - 2) != crc)
        return -3;
    f->type = buf[0];
    f->seq = get_u16(buf + 1);
    f->ack = get_u16(buf + 3);
    f->payload = buf + RIG_HEADER_SIZE;
    f->payload_len = (size_t)len - RIG_HEADER_SIZE - 2;
    return 0;
}

int rig_command_unpack(const uint8_t *p, size_t n, rig_command *c)
{
    if (n != RIG_COMMAND_SIZE)
        return -1;
    c->v_ref_mv = get_u16(p);
    c->enable = p[2] & 1;
    c->direction = (int8_t)p[3];
    for (int j = 0; j < 3; ++j)
        c->pulse_rate_mpps[j] = get_u32(p + 4 + 4 * j);
    for (int j = 0; j < 3; ++j)
        c->direction_j[j] = (int8_t)p[16 + j];
    c->step = get_u32(p + 19);
    c->dt_us = get_u32(p + 23);
    return 0;
}

int rig_command_valid(const rig_command *c)
{
    if (c->v_ref_mv > RIG_V_REF_MV_MAX || (c->direction != 1 && c->direction != -1))
        return 0;
    if (c->dt_us < RIG_DT_US_MIN || c->dt_us > RIG_DT_US_MAX)
        return 0;
    for (int j = 0; j < 3; ++j) {
        if (c->pulse_rate_mpps[j] > RIG_PULSE_RATE_MPPS_MAX)
            return 0;
        if (c->direction_j[j] < -1 || c->direction_j[j] > 1)
            return 0;
    }
    return 1;
}

int rig_hello_unpack(const uint8_t *p, size_t n, uint8_t *version, uint16_t *watchdog_ms)
{
    if (n != RIG_HELLO_SIZE)
        return -1;
    *version = p[0];
    *watchdog_ms = get_u16(p + 1);
    return 0;
}

int rig_watchdog_valid(uint16_t watchdog_ms)
{
    return watchdog_ms >= RIG_WATCHDOG_MS_MIN && watchdog_ms <= RIG_WATCHDOG_MS_MAX;
}

size_t rig_telemetry_pack(const rig_telemetry *t, uint8_t *p)
{
    p[0] = t->state;
    put_u16(p + 1, t->faults);
    put_u32(p + 3, t->time_us);
    put_u32(p + 7, (uint32_t)t->hall_centi_rpm);
    for (int j = 0; j < 3; ++j)
        put_u16(p + 11 + 2 * j, t->v_pot_mv[j]);
    return RIG_TELEMETRY_SIZE;
}

size_t rig_counters_pack(const rig_counters *c, uint8_t *p)
{
    const uint32_t v[8] = {c->frames_received, c->crc_errors, c->framing_errors, c->gaps,
                           c->duplicates, c->late, c->frames_sent, c->tx_dropped};
    for (int k = 0; k < 8; ++k)
        put_u32(p + 4 * k, v[k]);
    return RIG_COUNTERS_SIZE;
}

size_t rig_status_pack(uint8_t state, uint16_t faults, uint32_t time_us, uint8_t *p)
{
    p[0] = state;
    put_u16(p + 1, faults);
    put_u32(p + 3, time_us);
    return RIG_STATUS_SIZE;
}

size_t rig_nack_pack(uint8_t request, uint8_t code, uint8_t state, uint16_t faults, uint8_t *p)
{
    p[0] = request;
    p[1] = code;
    p[2] = state;
    put_u16(p + 3, faults);
    return RIG_NACK_SIZE;
}

size_t rig_identity_pack(uint8_t state, uint8_t capabilities, uint32_t serial,
                         const char *rig_id, const char *firmware, uint8_t *p)
{
    size_t n_rig = strlen(rig_id), n_fw = strlen(firmware);
    if (n_rig > 64) n_rig = 64;
    if (n_fw > 64) n_fw = 64;
    p[0] = RIG_PROTOCOL_VERSION;
    p[1] = state;
    p[2] = capabilities;
    put_u32(p + 3, serial);
    p[7] = (uint8_t)n_rig;
    memcpy(p + 8, rig_id, n_rig);
    p[8 + n_rig] = (uint8_t)n_fw;
    memcpy(p + 9 + n_rig, firmware, n_fw);
    return 9 + n_rig + n_fw;
}

void rig_rx_reset(rig_rx *rx)
{
    rx->len = 0;
    rx->overflow = 0;
}

int rig_rx_feed(rig_rx *rx, uint8_t b)
{
    if (b == 0) {
        int len = rx->overflow ? -1 : (int)rx->len;
        rig_rx_reset(rx);
        return len;
    }
    if (rx->len < sizeof rx->buf)
        rx->buf[rx->len++] = b;
    else
        rx->overflow = 1;
    return 0;
}
