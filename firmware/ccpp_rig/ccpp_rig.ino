// CCPP test rig firmware: the rig side of protocol version 1 (ccpp_cosim/hw/PROTOCOL.md).
//
// Board: Arduino Mega 2560 (ATmega2560, 16 MHz, 5 V). Compiled for it in CI (arduino-mk, see
// firmware/README.md) and for the host against a stub of the Arduino API whose pins are driven by
// the plant model (firmware/host/, RIG_HOST_BUILD): that build serves the protocol on a pty and is
// tested against the rig emulator (ccpp_cosim/hw/emulator.py). Limits: rig_limits.h, generated
// from ccpp_cosim/hw/limits.json.
//
// Electronics (pins below):
// - BLDC servo amplifier: enable (digital, active high), direction (digital), reference 0-10 V from
//   a 12-bit 3.9 kHz PWM (Timer1, OC1A) through a 2nd-order RC filter and a x2 op-amp stage
//   (0-5 V -> 0-10 V): 2.44 mV per count. (8-bit analogWrite gave 39 mV per count, against the
//   ~44 mV the default system's motor needs at 450 rpm: the speed loop limit-cycled 420-570 rpm.)
// - Three stepper drivers, STEP/DIR; steps come from a 20 kHz timer interrupt (phase accumulator),
//   so the highest rate is 10 000 pulse/s (one pulse per two ticks).
// - Three linear potentiometers (0-10 V) on A0-A2 through 2:1 dividers (10-bit ADC, 5 V reference).
// - Three Hall sensors on interrupt pins 2, 3, 18; the speed is 60 / (edge period x edges per rev).
// - Safety: software watchdog (host silence -> safe outputs, FAULT) and the AVR hardware watchdog
//   (a hung loop resets the MCU; setup() starts with safe outputs, state IDLE).

#include <avr/wdt.h>
#include <avr/interrupt.h>
#include "rig_protocol.h"

#ifndef RIG_WATCHDOG_MILLIS
#define RIG_WATCHDOG_MILLIS millis   // the host build's lockstep keeps it on the wall clock
#endif

#ifdef RIG_HOST_BUILD
#define RIG_CAPABILITIES (host_lockstep_enabled() ? 1 : 0)
#define RIG_FIRMWARE_NAME "fw-1.2-host"
#define RIG_HOST_HELLO() host_hello()
#define RIG_HOST_COMMAND(c) host_lockstep(c)
#define RIG_HOST_WIRE() host_wire(PIN_DRIVE_ENABLE, PIN_DRIVE_DIR, PIN_V_REF_PWM, PIN_STEP, \
                                  PIN_DIR, PIN_POT, PIN_HALL)
#else
#define RIG_CAPABILITIES 0                   // a real rig: no lockstep
#define RIG_FIRMWARE_NAME "fw-1.2"
#define RIG_HOST_HELLO()
#define RIG_HOST_COMMAND(c)
#define RIG_HOST_WIRE()
#endif

// ---------------------------------------------------------------- pins and constants
const uint8_t PIN_DRIVE_ENABLE = 22;
const uint8_t PIN_DRIVE_DIR = 23;
const uint8_t PIN_V_REF_PWM = 11;            // Timer1 OC1A; 12-bit fast PWM (set up in setup)
const uint16_t V_REF_PWM_TOP = 4095;         // ICR1: 16 MHz / 4096 = 3.9 kHz
const uint8_t PIN_STEP[3] = {30, 32, 34};
const uint8_t PIN_DIR[3] = {31, 33, 35};
const uint8_t PIN_POT[3] = {A0, A1, A2};
const uint8_t PIN_HALL[3] = {2, 3, 18};
const uint8_t PIN_ESTOP = 24;                // active low, pulled up

#ifndef RIG_SERIAL_BAUD
#define RIG_SERIAL_BAUD 1000000UL            // exact on the 16 MHz Mega (U2X); the [hil] link rate
#endif
const uint32_t SERIAL_BAUD = RIG_SERIAL_BAUD;  // other rates: make RIG_FLAGS=-DRIG_SERIAL_BAUD=N
const uint8_t MOTOR_POLES = 12;              // paper Table 2 (6 pole pairs)
const uint16_t HALL_EDGES_PER_REV = RIG_HALL_EDGES_PER_REV;  // 3 sensors x 2 edges x poles/2
const uint32_t HALL_ZERO_US = 200000UL;      // no edge for this long: the speed reads 0
const uint32_t STEP_TICK_HZ = 20000UL;       // one pulse per two ticks: RIG_PULSE_RATE_MPPS_MAX
const uint32_t SERIAL_NUMBER = 1;

// ---------------------------------------------------------------- state
static uint8_t rig_state = RIG_IDLE;
static uint16_t fault_flags = 0;
static uint32_t watchdog_ms = 500;
static uint32_t last_rx_ms = 0;
static uint16_t tx_seq = 0;
static uint16_t last_host_seq = 0;
static bool host_seq_known = false;
static rig_rx rx;
static rig_counters counters;                // the rig's end of the link (GET_COUNTERS)
static rig_command applied;                  // what the outputs are doing now
static bool stall_armed = false;             // drive enabled with a reference above the threshold
static uint32_t stall_armed_ms = 0;
static uint32_t stall_edges_seen = 0;        // Hall edge count when the check was armed

// Step generation, shared with the timer ISR.
static volatile uint32_t step_increment[3];  // phase increment per tick, 2^32 = one pulse
static volatile uint32_t step_phase[3];
static volatile uint8_t step_high[3];

// Hall timing, shared with the pin ISRs.
static volatile uint32_t hall_last_edge_us = 0;
static volatile uint32_t hall_last_edge_ms = 0;
static volatile uint32_t hall_period_us = 0;
static volatile uint32_t hall_edges = 0;

// ---------------------------------------------------------------- outputs
static void write_v_ref(uint16_t mv)
{
    // 0-10000 mV -> 0-4095 duty of the 0-5 V PWM, doubled by the analogue stage.
    uint32_t duty = ((uint32_t)mv * V_REF_PWM_TOP + 5000UL) / 10000UL;
    OCR1A = (uint16_t)duty;
}

static void apply_outputs(const rig_command *c)
{
    noInterrupts();
    for (uint8_t j = 0; j < 3; ++j) {
        uint32_t rate = c->direction_j[j] == 0 ? 0 : c->pulse_rate_mpps[j];
        // increment = rate / 1000 / STEP_TICK_HZ * 2^32
        step_increment[j] = (uint32_t)(((uint64_t)rate << 32) / (1000ULL * STEP_TICK_HZ));
    }
    interrupts();
    for (uint8_t j = 0; j < 3; ++j)
        digitalWrite(PIN_DIR[j], c->direction_j[j] > 0 ? HIGH : LOW);
    digitalWrite(PIN_DRIVE_DIR, c->direction > 0 ? HIGH : LOW);
    write_v_ref(c->enable ? c->v_ref_mv : 0);
    digitalWrite(PIN_DRIVE_ENABLE, c->enable ? HIGH : LOW);
    applied = *c;
}

// Motor disabled, reference 0 V, no step pulses (the drivers stay energised: actuators held).
static void make_safe(void)
{
    digitalWrite(PIN_DRIVE_ENABLE, LOW);
    write_v_ref(0);
    noInterrupts();
    for (uint8_t j = 0; j < 3; ++j)
        step_increment[j] = 0;
    interrupts();
    applied.enable = 0;
    applied.v_ref_mv = 0;
    for (uint8_t j = 0; j < 3; ++j)
        applied.pulse_rate_mpps[j] = 0;
    stall_armed = false;
}

static void enter_fault(uint16_t flag)
{
    make_safe();
    fault_flags |= flag;
    rig_state = RIG_FAULT;
}

// ---------------------------------------------------------------- interrupts
ISR(TIMER3_COMPA_vect)
{
    for (uint8_t j = 0; j < 3; ++j) {
        if (step_high[j]) {                       // end the pulse one tick later (50 us wide)
            digitalWrite(PIN_STEP[j], LOW);
            step_high[j] = 0;
        }
        // the phase runs on every tick: skipping it on the ticks that end a pulse lost one
        // tick in each pulse period (2000 pulse/s came out as 1818, found in the loop)
        uint32_t before = step_phase[j];
        step_phase[j] = before + step_increment[j];
        if (step_phase[j] < before) {             // wrapped: one pulse due
            digitalWrite(PIN_STEP[j], HIGH);
            step_high[j] = 1;
        }
    }
}

static void hall_edge(void)
{
    uint32_t now = micros();
    hall_period_us = now - hall_last_edge_us;
    hall_last_edge_us = now;
    hall_last_edge_ms = millis();
    ++hall_edges;
}

// ---------------------------------------------------------------- sensors
static int32_t hall_centi_rpm(void)
{
    noInterrupts();
    uint32_t period = hall_period_us, last = hall_last_edge_us;
    interrupts();
    uint32_t since = micros() - last;
    if (period == 0 || since > HALL_ZERO_US)
        return 0;
    if (since > period)
        period = since;                          // slowing down: the open interval bounds it
    // rpm = 60e6 / (period_us * edges_per_rev); x100 for the wire
    int32_t centi = (int32_t)(6000000000ULL / ((uint64_t)period * HALL_EDGES_PER_REV));
    return applied.direction < 0 ? -centi : centi;
}

static uint16_t pot_mv(uint8_t j)
{
    // 0-1023 counts of 0-5 V behind a 2:1 divider: 0-10 V
    return (uint16_t)(((uint32_t)analogRead(PIN_POT[j]) * 10000UL + 511UL) / 1023UL);
}

// Armed from the moment the drive is enabled with a reference above the threshold (not from the
// last edge, which may be long ago): the first edge is due within the grace time, each next one
// within the edge time (PROTOCOL.md, stall interlock).
static void check_stall(void)
{
    bool live = rig_state == RIG_RUNNING && applied.enable && applied.v_ref_mv > RIG_STALL_V_REF_MV;
    if (!live) {
        stall_armed = false;
        return;
    }
    noInterrupts();
    uint32_t edges = hall_edges, last_edge = hall_last_edge_ms;
    interrupts();
    // after the edge's time is read: an edge between the two reads could otherwise be a
    // millisecond after now, and now - last_edge wrap to 2^32 - 1 (a healthy motor faulted)
    uint32_t now = millis();
    if (!stall_armed) {
        stall_armed = true;
        stall_armed_ms = now;
        stall_edges_seen = edges;
        return;
    }
    bool stalled = now - stall_armed_ms > RIG_STALL_GRACE_MS
                   && (edges == stall_edges_seen || now - last_edge > RIG_STALL_EDGE_MS);
    if (stalled)
        enter_fault(RIG_F_HALL_STALL);
}

static void check_interlocks(void)
{
    if (digitalRead(PIN_ESTOP) == LOW && rig_state != RIG_FAULT)
        enter_fault(RIG_F_ESTOP);
    check_stall();
    if ((rig_state == RIG_ARMED || rig_state == RIG_RUNNING)
        && RIG_WATCHDOG_MILLIS() - last_rx_ms > watchdog_ms)
        enter_fault(RIG_F_WATCHDOG);
}

// ---------------------------------------------------------------- replies
static void send_frame(uint8_t type, uint16_t ack, const uint8_t *payload, size_t n)
{
    uint8_t wire[RIG_MAX_WIRE];
    size_t len = rig_frame_encode(type, ++tx_seq, ack, payload, n, wire);
    if (Serial.write(wire, len) < len)
        ++counters.tx_dropped;
    ++counters.frames_sent;
}

static void send_nack(const rig_frame *f, uint8_t code)
{
    uint8_t p[RIG_NACK_SIZE];
    send_frame(RIG_NACK, f->seq, p, rig_nack_pack(f->type, code, rig_state, fault_flags, p));
}

static void send_status(const rig_frame *f)
{
    uint8_t p[RIG_STATUS_SIZE];
    send_frame(RIG_STATUS, f->seq, p, rig_status_pack(rig_state, fault_flags, micros(), p));
}

static void send_telemetry(const rig_frame *f)
{
    rig_telemetry t;
    t.state = rig_state;
    t.faults = fault_flags;
    t.time_us = micros();
    t.hall_centi_rpm = hall_centi_rpm();
    for (uint8_t j = 0; j < 3; ++j)
        t.v_pot_mv[j] = pot_mv(j);
    uint8_t p[RIG_TELEMETRY_SIZE];
    send_frame(RIG_TELEMETRY, f->seq, p, rig_telemetry_pack(&t, p));
}

// ---------------------------------------------------------------- host build, lockstep
#ifdef RIG_HOST_BUILD
// The host build in lockstep (firmware/host/): a COMMAND of a new step advances the plant by its
// dt in slices, the interlocks checked after each slice as the main loop would.
static bool host_step_known = false;
static uint32_t host_last_step = 0;

static void host_lockstep(const rig_command *c)
{
    if (!host_lockstep_enabled() || (host_step_known && c->step == host_last_step))
        return;
    host_step_known = true;
    host_last_step = c->step;
    uint32_t done = 0;
    while (done < c->dt_us && rig_state == RIG_RUNNING) {
        uint32_t slice = c->dt_us - done < HOST_SLICE_US ? c->dt_us - done : HOST_SLICE_US;
        host_run_plant(slice);
        done += slice;
        check_interlocks();
    }
}

static void host_hello(void)
{
    host_step_known = false;
    host_reset_plant();
}
#endif

// ---------------------------------------------------------------- requests
static void handle(const rig_frame *f)
{
    switch (f->type) {
    case RIG_HELLO: {
        uint8_t version;
        uint16_t ms;
        if (rig_hello_unpack(f->payload, f->payload_len, &version, &ms) != 0) { send_nack(f, RIG_BAD_LENGTH); return; }
        if (version != RIG_PROTOCOL_VERSION) { send_nack(f, RIG_BAD_VERSION); return; }
        if (!rig_watchdog_valid(ms)) { send_nack(f, RIG_BAD_VALUE); return; }
        watchdog_ms = ms;
        make_safe();
        RIG_HOST_HELLO();
        if (rig_state != RIG_FAULT)
            rig_state = RIG_IDLE;
        uint8_t p[9 + 64 + 64];
        send_frame(RIG_IDENTITY, f->seq, p,
                   rig_identity_pack(rig_state, RIG_CAPABILITIES, SERIAL_NUMBER, "ccpp-rig",
                                     RIG_FIRMWARE_NAME, p));
        return;
    }
    case RIG_ARM:
        if (rig_state != RIG_IDLE && rig_state != RIG_ARMED) { send_nack(f, RIG_BAD_STATE); return; }
        rig_state = RIG_ARMED;
        send_status(f);
        return;
    case RIG_SAFE:
        make_safe();
        if (rig_state != RIG_FAULT)
            rig_state = RIG_IDLE;
        send_status(f);
        return;
    case RIG_CLEAR_FAULT:
        if (rig_state != RIG_FAULT && rig_state != RIG_IDLE) { send_nack(f, RIG_BAD_STATE); return; }
        make_safe();
        fault_flags = 0;
        rig_state = RIG_IDLE;
        send_status(f);
        return;
    case RIG_HEARTBEAT:
        send_telemetry(f);
        return;
    case RIG_GET_COUNTERS: {
        uint8_t p[RIG_COUNTERS_SIZE];
        send_frame(RIG_COUNTERS, f->seq, p, rig_counters_pack(&counters, p));
        return;
    }
    case RIG_COMMAND: {
        rig_command c;
        if (rig_command_unpack(f->payload, f->payload_len, &c) != 0) { send_nack(f, RIG_BAD_LENGTH); return; }
        if (rig_state != RIG_ARMED && rig_state != RIG_RUNNING) { send_nack(f, RIG_BAD_STATE); return; }
        if (!rig_command_valid(&c)) {
            enter_fault(RIG_F_BAD_COMMAND);
            send_nack(f, RIG_BAD_VALUE);
            return;
        }
        apply_outputs(&c);                       // absolute values: a retried step is harmless
        rig_state = RIG_RUNNING;
        check_stall();                           // arms the stall check as the drive goes live
        RIG_HOST_COMMAND(&c);                    // host build in lockstep: the plant's dt
        send_telemetry(f);
        return;
    }
    default:
        send_nack(f, RIG_UNKNOWN_TYPE);
    }
}

static void receive(void)
{
    while (Serial.available() > 0) {
        int len = rig_rx_feed(&rx, (uint8_t)Serial.read());
        if (len < 0)
            ++counters.framing_errors;           // overlong chunk, dropped
        if (len <= 0)
            continue;                            // mid-frame or idle delimiter
        uint8_t buf[RIG_MAX_FRAME];
        rig_frame f;
        int status = rig_frame_decode(rx.buf, (size_t)len, buf, sizeof buf, &f);
        if (status != 0) {                       // corrupt: resync at the next delimiter
            if (status == -3)
                ++counters.crc_errors;
            else
                ++counters.framing_errors;
            continue;
        }
        ++counters.frames_received;
        last_rx_ms = RIG_WATCHDOG_MILLIS();
        if (f.type == RIG_HELLO)
            host_seq_known = false;              // a new session
        if (host_seq_known) {
            uint16_t diff = (uint16_t)(f.seq - last_host_seq);
            if (diff == 0 || diff >= 0x8000) {   // duplicate or late: already handled
                ++(diff == 0 ? counters.duplicates : counters.late);
                continue;
            }
            counters.gaps += diff - 1u;
        }
        last_host_seq = f.seq;
        host_seq_known = true;
        handle(&f);
    }
}

// ---------------------------------------------------------------- Arduino entry points
void setup()
{
    wdt_disable();
    RIG_HOST_WIRE();
    pinMode(PIN_DRIVE_ENABLE, OUTPUT);
    digitalWrite(PIN_DRIVE_ENABLE, LOW);         // safe before anything else
    pinMode(PIN_DRIVE_DIR, OUTPUT);
    pinMode(PIN_V_REF_PWM, OUTPUT);
    pinMode(PIN_ESTOP, INPUT_PULLUP);
    for (uint8_t j = 0; j < 3; ++j) {
        pinMode(PIN_STEP[j], OUTPUT);
        pinMode(PIN_DIR[j], OUTPUT);
        pinMode(PIN_HALL[j], INPUT_PULLUP);
        attachInterrupt(digitalPinToInterrupt(PIN_HALL[j]), hall_edge, CHANGE);
    }
    // Timer1: fast PWM mode 14 (TOP = ICR1), non-inverting on OC1A (pin 11), prescaler 1
    TCCR1A = (1 << COM1A1) | (1 << WGM11);
    TCCR1B = (1 << WGM13) | (1 << WGM12) | (1 << CS10);
    ICR1 = V_REF_PWM_TOP;
    make_safe();
    // Timer3: CTC at STEP_TICK_HZ for the step generator.
    noInterrupts();
    TCCR3A = 0;
    TCCR3B = (1 << WGM32) | (1 << CS31);         // CTC, prescaler 8 -> 2 MHz
    OCR3A = (uint16_t)(2000000UL / STEP_TICK_HZ - 1);
    TIMSK3 = (1 << OCIE3A);
    interrupts();
    rig_rx_reset(&rx);
    Serial.begin(SERIAL_BAUD);
    last_rx_ms = RIG_WATCHDOG_MILLIS();
    wdt_enable(WDTO_120MS);                      // hardware watchdog: a hung loop resets to safe
}

void loop()
{
    wdt_reset();
    receive();
    check_interlocks();
}
