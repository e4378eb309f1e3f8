// The rig firmware on the host: ccpp_rig.ino's setup() and loop() against the stub in Arduino.h.
//
// Serial is the master end of a pty whose slave path is printed first on stdout ("pty PATH").
// The pins are driven by a plant model on the other end of stdin/stdout, one line per slice:
//   out: "step DT_US ENABLE DIRECTION V_REF_MV N1 N2 N3 D1 D2 D3"  (pulses counted on the STEP
//        pins over the slice, the DIR pins' direction +1/-1, 0 where no pulse; the reference the
//        Timer1 PWM duty gives, 0-10 V in ICR1 steps, to the nearest mV)
//   out: "reset" (lockstep: a HELLO restarts the plant)
//   in:  "reading HALL_RPM V_POT_1 V_POT_2 V_POT_3"
// A slice is exchanged in parts of at most --plant-slice-us (default 1000; the plant's own step,
// or a multiple), so that the Hall edges follow the speed within the slice.
// The Hall sensors' edges are generated from the plant's speed (36 per revolution) and call the
// sketch's pin interrupt; the potentiometers are read through the 10-bit ADC (0-10 V behind the
// 2:1 divider); the step timer's interrupt runs every 50 us of the clock.
//
// Clock: "--lockstep" (the emulator's lockstep): the clock is the plant's time, advanced by the
// dt of each COMMAND of a new step and back to 0 at each HELLO; the watchdog runs on the wall
// clock. "--realtime": the clock is the wall clock, the plant stepped with it in slices of at
// least 1 ms. The Hall edges then come on the clock, at the plant's latest speed, whenever the
// sketch reads the clock or enters a critical section (as a motor's edges come whatever the
// plant's computing does): fired in plant time, which trails the clock by up to a slice, they
// made the sketch's bound for a slowing motor (no edge for longer than the last period) read a
// steady 450 rpm as low as 200, and the paced loop swing by +-250 rpm. A plant that cannot keep
// up (a loaded host) must not look like a stalled motor: the clock then runs at most
// HOST_SLICE_US ahead of the plant (so the sketch's interlocks judge Hall edges and time alike),
// and the rig's time falls behind the wall clock, which the host sees in the telemetry's
// time_us; the watchdog stays on the wall clock.
#include "Arduino.h"
#include "host_pty.h"
#include "rig_limits.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

void setup(void);
void loop(void);

HostSerial Serial;
volatile uint8_t TCCR1A, TCCR1B, TCCR3A, TCCR3B, TIMSK3;
volatile uint16_t OCR1A, ICR1, OCR3A;

namespace {

const uint32_t TICK_US = 50;                 // the sketch's 20 kHz step timer
const int N_PINS = 70;
uint32_t plant_slice_us = 1000;              // --plant-slice-us: one plant exchange

int pty_master = -1;
bool lockstep = true;
uint8_t pin_value[N_PINS];
uint8_t pin_mode[N_PINS];

struct Wiring {
    uint8_t enable, direction, v_ref_pwm, step[3], dir[3], pot[3], hall[3];
} wiring;
bool wired = false;

void (*hall_isr)(void) = nullptr;
uint32_t pulses[3];

double hall_rpm = 0.0, v_pot[3] = {0.0, 0.0, 0.0};
double hall_next_us = -1.0;                  // clock time of the next Hall edge (< 0: none)

// the clock
uint64_t boot_ns = 0, clock_us = 0, plant_mark_us = 0;
bool clock_held = false;                     // in a plant slice or an edge's interrupt: set by hand

uint64_t wall_us(void)
{
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ((uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec - boot_ns) / 1000ULL;
}

// ---------------------------------------------------------------- the plant's end
void read_reading(void)
{
    char line[256];
    if (!fgets(line, sizeof line, stdin))
        exit(0);                             // the plant is gone: so is the rig
    double h, p1, p2, p3;
    if (sscanf(line, "reading %lf %lf %lf %lf", &h, &p1, &p2, &p3) != 4) {
        fprintf(stderr, "host rig: bad plant line: %s", line);
        exit(2);
    }
    hall_rpm = h;
    v_pot[0] = p1, v_pot[1] = p2, v_pot[2] = p3;
}

int direction_of(uint8_t pin) { return pin_value[pin] ? 1 : -1; }

double hall_interval_us(void)
{
    double rpm = fabs(hall_rpm);
    return rpm < 1e-3 ? -1.0 : 60e6 / (rpm * RIG_HALL_EDGES_PER_REV);
}

// The Hall edges due by the clock, at the plant's latest speed.
void fire_hall_edges(void)
{
    double interval = hall_interval_us();
    if (interval < 0.0) {
        hall_next_us = -1.0;
        return;
    }
    if (hall_next_us < 0.0)
        hall_next_us = (double)clock_us + interval;
    uint64_t now = clock_us;
    bool held = clock_held;
    clock_held = true;
    while (hall_next_us <= (double)now) {
        clock_us = (uint64_t)hall_next_us;   // the interrupt reads the edge's time
        if (hall_isr)
            hall_isr();
        hall_next_us += interval;
    }
    clock_us = now;
    clock_held = held;
}

// Real time: the clock to the wall clock (at most one slice ahead of the plant), the motor's
// Hall edges due by then delivered (so the sketch never reads a time past an edge not yet
// given to it, as on the board).
uint64_t sync_clock(void)
{
    if (!clock_held && !lockstep) {
        uint64_t w = wall_us();
        uint64_t ahead = plant_mark_us + HOST_SLICE_US;   // the plant's time plus one slice
        uint64_t c = w < ahead ? w : ahead;
        if (c > clock_us) {
            clock_us = c;
            fire_hall_edges();
        }
    }
    return clock_us;
}

// One slice of plant time: the step timer (and in lockstep the Hall edges) over it, then the
// plant's step.
void run_exchange(uint64_t start_us, uint32_t dt_us)
{
    clock_held = true;
    memset(pulses, 0, sizeof pulses);
    for (uint32_t t = TICK_US; t <= dt_us; t += TICK_US) {
        clock_us = start_us + t;
        if (lockstep)
            fire_hall_edges();
        TIMER3_COMPA_vect();
    }
    clock_us = start_us + dt_us;
    if (lockstep)
        fire_hall_edges();
    int enable = pin_value[wiring.enable] ? 1 : 0;
    long v_ref_mv = ICR1 ? lround(OCR1A * 10000.0 / ICR1) : 0;   // Timer1 PWM, 0-10 V
    int d[3];
    for (int j = 0; j < 3; ++j)
        d[j] = pulses[j] ? direction_of(wiring.dir[j]) : 0;
    printf("step %u %d %d %ld %u %u %u %d %d %d\n", dt_us, enable, direction_of(wiring.direction),
           v_ref_mv, pulses[0], pulses[1], pulses[2], d[0], d[1], d[2]);
    fflush(stdout);
    read_reading();
    double interval = hall_interval_us();    // a new speed: the next edge from the last one
    if (interval < 0.0)
        hall_next_us = -1.0;
    else if (hall_next_us < 0.0)
        hall_next_us = (double)clock_us + interval;
    clock_held = false;
}

// Plant time in exchanges of at most plant_slice_us, so that the Hall edges follow the speed.
void run_slice(uint64_t start_us, uint32_t dt_us)
{
    for (uint32_t done = 0; done < dt_us;) {
        uint32_t part = dt_us - done < plant_slice_us ? dt_us - done : plant_slice_us;
        run_exchange(start_us + done, part);
        done += part;
    }
}

// ---------------------------------------------------------------- the pty
void open_pty(void) { pty_master = host_open_pty("host rig"); }

uint8_t rx_buf[4096];
size_t rx_len = 0, rx_pos = 0;

void idle(void)
{
    if (rx_pos < rx_len)
        return;
    pollfd fds[2] = {{pty_master, POLLIN, 0}, {0, 0, 0}};
    poll(fds, 1, 1);                         // at most 1 ms: the loop need not spin
}

}  // namespace

// ---------------------------------------------------------------- the Arduino API
void pinMode(uint8_t pin, uint8_t mode)
{
    pin_mode[pin] = mode;
    if (mode == INPUT_PULLUP)
        pin_value[pin] = HIGH;
}

void digitalWrite(uint8_t pin, uint8_t value)
{
    if (wired)
        for (int j = 0; j < 3; ++j)
            if (pin == wiring.step[j] && value && !pin_value[pin])
                ++pulses[j];
    pin_value[pin] = value ? HIGH : LOW;
}

int digitalRead(uint8_t pin) { return pin_value[pin]; }

void analogWrite(uint8_t, int) {}
int analogRead(uint8_t pin)
{
    for (int j = 0; j < 3; ++j)
        if (wired && pin == wiring.pot[j]) {
            long counts = lround(v_pot[j] / 10.0 * 1023.0);
            return (int)(counts < 0 ? 0 : counts > 1023 ? 1023 : counts);
        }
    return 0;
}

uint32_t micros(void) { return (uint32_t)sync_clock(); }
uint32_t millis(void) { return (uint32_t)(sync_clock() / 1000ULL); }
uint32_t host_wall_millis(void) { return (uint32_t)(wall_us() / 1000ULL); }
void noInterrupts(void) { sync_clock(); }   // edges due come before a critical section
void interrupts(void) {}
void attachInterrupt(uint8_t, void (*isr)(void), int) { hall_isr = isr; }
uint8_t digitalPinToInterrupt(uint8_t pin) { return pin; }

void HostSerial::begin(uint32_t) {}

int HostSerial::available(void)
{
    if (rx_pos >= rx_len) {
        ssize_t n = ::read(pty_master, rx_buf, sizeof rx_buf);
        rx_pos = 0;
        rx_len = n > 0 ? (size_t)n : 0;
    }
    return (int)(rx_len - rx_pos);
}

int HostSerial::read(void) { return available() > 0 ? rx_buf[rx_pos++] : -1; }

size_t HostSerial::write(const uint8_t *data, size_t n)
{
    // a UART sends whether or not anyone listens: what the pty cannot take now is lost
    ssize_t written = ::write(pty_master, data, n);
    return written > 0 ? (size_t)written : 0;
}

bool host_lockstep_enabled(void) { return lockstep; }

void host_run_plant(uint32_t dt_us)
{
    run_slice(clock_us, dt_us);
}

void host_reset_plant(void)
{
    if (!lockstep)
        return;
    printf("reset\n");
    fflush(stdout);
    read_reading();
    hall_next_us = -1.0;
    clock_us = 0;                            // as the emulator's plant time
}

void host_wire(uint8_t enable, uint8_t direction, uint8_t v_ref_pwm, const uint8_t step[3],
               const uint8_t dir[3], const uint8_t pot[3], const uint8_t hall[3])
{
    wiring.enable = enable, wiring.direction = direction, wiring.v_ref_pwm = v_ref_pwm;
    memcpy(wiring.step, step, 3);
    memcpy(wiring.dir, dir, 3);
    memcpy(wiring.pot, pot, 3);
    memcpy(wiring.hall, hall, 3);
    wired = true;
}

int main(int argc, char **argv)
{
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--realtime") == 0)
            lockstep = false;
        else if (strcmp(argv[i], "--lockstep") == 0)
            lockstep = true;
        else if (strcmp(argv[i], "--plant-slice-us") == 0 && i + 1 < argc
                 && (plant_slice_us = (uint32_t)strtoul(argv[++i], nullptr, 10)) > 0)
            continue;
        else {
            fprintf(stderr, "usage: %s [--lockstep | --realtime] [--plant-slice-us N]\n",
                    argv[0]);
            return 2;
        }
    }
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    boot_ns = (uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec;
    open_pty();
    printf("reset\n");                       // the plant's first reading, before setup()
    fflush(stdout);
    read_reading();
    setup();
    for (;;) {
        loop();
        if (!lockstep) {
            uint64_t now = sync_clock(), wall = wall_us();
            if (wall - plant_mark_us >= plant_slice_us) {
                // whole plant steps up to the wall clock (a system plant rounds any other step);
                // a plant slower than real time falls behind, and the clock with it
                uint64_t parts = (wall - plant_mark_us) / plant_slice_us;
                uint64_t most = HOST_SLICE_US / plant_slice_us ? HOST_SLICE_US / plant_slice_us : 1;
                uint64_t dt = (parts < most ? parts : most) * plant_slice_us;
                run_slice(plant_mark_us, (uint32_t)dt);
                plant_mark_us += dt;
                clock_us = now;                  // the slice ran the clock over plant time
                sync_clock();
            }
        }
        idle();
    }
}
