/* Host-side check of the firmware's protocol code against ccpp_cosim/hw/test_vectors.json.
 * The pytest side (tests/test_hw_protocol.py) turns the JSON into lines on stdin:
 *   crc HEX CRC | cobs RAW ENC | frame TYPE SEQ ACK PAYLOAD FRAME WIRE
 *   command PAYLOAD v_ref_mv enable direction r1 r2 r3 d1 d2 d3 step dt_us
 *   telemetry PAYLOAD state faults time_us hall_centi_rpm p1 p2 p3
 *   status PAYLOAD state faults time_us | nack PAYLOAD request code state faults
 *   identity PAYLOAD state capabilities serial rig_id firmware
 *   valid_command PAYLOAD 0|1 | valid_hello PAYLOAD 0|1   (the limits table's verdict)
 *   counters PAYLOAD received crc framing gaps duplicates late sent dropped
 * ("-" is an empty hex string). Prints "ok N" and exits 0 when every line matches. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../ccpp_rig/rig_protocol.h"

static int failures = 0, checks = 0;

static size_t unhex(const char *s, uint8_t *out)
{
    size_t n = 0;
    if (strcmp(s, "-") == 0)
        return 0;
    for (; s[0] && s[1]; s += 2) {
        unsigned v;
        sscanf(s, "%2x", &v);
        out[n++] = (uint8_t)v;
    }
    return n;
}

static void expect(int ok, int line, const char *what)
{
    ++checks;
    if (!ok) {
        ++failures;
        printf("FAIL line %d: %s\n", line, what);
    }
}

static int same(const uint8_t *a, size_t na, const uint8_t *b, size_t nb)
{
    return na == nb && memcmp(a, b, na) == 0;
}

int main(void)
{
    char text[4096], kind[32], h1[1200], h2[1200], h3[1200];
    static uint8_t a[600], b[600], c[600];
    int line = 0;
    while (fgets(text, sizeof text, stdin)) {
        ++line;
        if (sscanf(text, "%31s", kind) != 1)
            continue;
        if (strcmp(kind, "crc") == 0) {
            unsigned crc;
            sscanf(text, "%*s %1199s %x", h1, &crc);
            size_t n = unhex(h1, a);
            expect(rig_crc16(a, n) == crc, line, "crc");
        } else if (strcmp(kind, "cobs") == 0) {
            sscanf(text, "%*s %1199s %1199s", h1, h2);
            size_t n_raw = unhex(h1, a), n_enc = unhex(h2, b);
            size_t n_out = rig_cobs_encode(a, n_raw, c);
            expect(same(c, n_out, b, n_enc), line, "cobs encode");
            int n_dec = rig_cobs_decode(b, n_enc, c, sizeof c);
            expect(n_dec >= 0 && same(c, (size_t)n_dec, a, n_raw), line, "cobs decode");
        } else if (strcmp(kind, "frame") == 0) {
            unsigned type, seq, ack;
            char hp[600];
            sscanf(text, "%*s %u %u %u %599s %1199s %1199s", &type, &seq, &ack, hp, h2, h3);
            uint8_t payload[300], raw[RIG_MAX_FRAME], wire[RIG_MAX_WIRE], dec[RIG_MAX_FRAME];
            size_t n_p = unhex(hp, payload), n_frame = unhex(h2, a), n_wire = unhex(h3, b);
            size_t n_raw = rig_frame_pack((uint8_t)type, (uint16_t)seq, (uint16_t)ack, payload,
                                          n_p, raw);
            expect(same(raw, n_raw, a, n_frame), line, "frame pack");
            size_t n_w = rig_frame_encode((uint8_t)type, (uint16_t)seq, (uint16_t)ack, payload,
                                          n_p, wire);
            expect(same(wire, n_w, b, n_wire), line, "frame encode");
            rig_rx rx;
            rig_rx_reset(&rx);
            int chunk = 0;
            for (size_t i = 0; i < n_wire; ++i)
                chunk = rig_rx_feed(&rx, b[i]);
            rig_frame f;
            int status = chunk > 0 ? rig_frame_decode(rx.buf, (size_t)chunk, dec, sizeof dec, &f) : -9;
            expect(status == 0 && f.type == type && f.seq == seq && f.ack == ack
                   && same(f.payload, f.payload_len, payload, n_p), line, "frame decode");
            if (n_wire > 3) {            /* one flipped bit (kept non-zero) must fail the check */
                memcpy(c, b, n_wire);
                c[2] ^= (c[2] == 0x01) ? 0x02 : 0x01;
                expect(rig_frame_decode(c, n_wire - 1, dec, sizeof dec, &f) != 0, line,
                       "corrupt frame rejected");
            }
        } else if (strcmp(kind, "command") == 0) {
            long v[12];
            sscanf(text, "%*s %1199s %ld %ld %ld %ld %ld %ld %ld %ld %ld %ld %ld", h1, &v[0],
                   &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8], &v[9], &v[10]);
            size_t n = unhex(h1, a);
            rig_command cmd;
            int ok = rig_command_unpack(a, n, &cmd) == 0 && cmd.v_ref_mv == v[0]
                     && cmd.enable == v[1] && cmd.direction == v[2];
            for (int j = 0; j < 3; ++j)
                ok = ok && cmd.pulse_rate_mpps[j] == (uint32_t)v[3 + j]
                     && cmd.direction_j[j] == v[6 + j];
            ok = ok && cmd.step == (uint32_t)v[9] && cmd.dt_us == (uint32_t)v[10];
            expect(ok && rig_command_valid(&cmd), line, "command unpack");
        } else if (strcmp(kind, "telemetry") == 0) {
            long v[8];
            sscanf(text, "%*s %1199s %ld %ld %ld %ld %ld %ld %ld", h1, &v[0], &v[1], &v[2],
                   &v[3], &v[4], &v[5], &v[6]);
            size_t n = unhex(h1, a);
            rig_telemetry t = {(uint8_t)v[0], (uint16_t)v[1], (uint32_t)v[2], (int32_t)v[3],
                               {(uint16_t)v[4], (uint16_t)v[5], (uint16_t)v[6]}};
            size_t m = rig_telemetry_pack(&t, c);
            expect(same(c, m, a, n), line, "telemetry pack");
        } else if (strcmp(kind, "status") == 0) {
            long v[3];
            sscanf(text, "%*s %1199s %ld %ld %ld", h1, &v[0], &v[1], &v[2]);
            size_t n = unhex(h1, a);
            size_t m = rig_status_pack((uint8_t)v[0], (uint16_t)v[1], (uint32_t)v[2], c);
            expect(same(c, m, a, n), line, "status pack");
        } else if (strcmp(kind, "nack") == 0) {
            long v[4];
            sscanf(text, "%*s %1199s %ld %ld %ld %ld", h1, &v[0], &v[1], &v[2], &v[3]);
            size_t n = unhex(h1, a);
            size_t m = rig_nack_pack((uint8_t)v[0], (uint8_t)v[1], (uint8_t)v[2],
                                     (uint16_t)v[3], c);
            expect(same(c, m, a, n), line, "nack pack");
        } else if (strcmp(kind, "identity") == 0) {
            long v[3];
            char rig[80], fw[80];
            sscanf(text, "%*s %1199s %ld %ld %ld %79s %79s", h1, &v[0], &v[1], &v[2], rig, fw);
            size_t n = unhex(h1, a);
            size_t m = rig_identity_pack((uint8_t)v[0], (uint8_t)v[1], (uint32_t)v[2], rig, fw, c);
            expect(same(c, m, a, n), line, "identity pack");
        } else if (strcmp(kind, "counters") == 0) {
            unsigned long v[8];
            sscanf(text, "%*s %1199s %lu %lu %lu %lu %lu %lu %lu %lu", h1, &v[0], &v[1], &v[2],
                   &v[3], &v[4], &v[5], &v[6], &v[7]);
            size_t n = unhex(h1, a);
            rig_counters k = {(uint32_t)v[0], (uint32_t)v[1], (uint32_t)v[2], (uint32_t)v[3],
                              (uint32_t)v[4], (uint32_t)v[5], (uint32_t)v[6], (uint32_t)v[7]};
            size_t m = rig_counters_pack(&k, c);
            expect(same(c, m, a, n), line, "counters pack");
        } else if (strcmp(kind, "valid_command") == 0) {
            int verdict;
            sscanf(text, "%*s %1199s %d", h1, &verdict);
            size_t n = unhex(h1, a);
            rig_command cmd;
            expect(rig_command_unpack(a, n, &cmd) == 0 && rig_command_valid(&cmd) == verdict,
                   line, "command limits");
        } else if (strcmp(kind, "valid_hello") == 0) {
            int verdict;
            uint8_t version;
            uint16_t ms;
            sscanf(text, "%*s %1199s %d", h1, &verdict);
            size_t n = unhex(h1, a);
            expect(rig_hello_unpack(a, n, &version, &ms) == 0 && rig_watchdog_valid(ms) == verdict,
                   line, "hello limits");
        } else {
            expect(0, line, "unknown line kind");
        }
    }
    if (failures) {
        printf("%d of %d checks failed\n", failures, checks);
        return 1;
    }
    printf("ok %d\n", checks);
    return 0;
}
