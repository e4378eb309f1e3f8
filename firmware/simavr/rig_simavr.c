// The rig firmware's ATmega2560 build (firmware/ccpp_rig, arduino-mk) on simavr, its UART0 on a
// pty, paced to the wall clock; the protocol's timing measured in simulated time.
//
//   rig_simavr FIRMWARE.elf [--freq HZ]
//
// Prints "pty PATH" first. Bytes the host writes to the pty go into UART0's receive FIFO while
// the UART signals room (XON), at its baud rate as simavr models it; each byte the firmware
// sends leaves on the pty. For each reply frame (its 0x00 delimiter sent) it prints
//   "reply US"
// the simulated microseconds from the first byte of the request that preceded it entering the
// UART to the reply's delimiter written to it: the request's wire time, the firmware's work and
// the reply's wire time but for its last byte. The E-stop input (pin 24, PA2, active low) is held high: no button pressed.
// Host load slows the simulation (the clock falls behind the wall) but not its figures.
#define _GNU_SOURCE
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "host_pty.h"               // firmware/host
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

static avr_t *avr;
static int pty_master = -1;
static int xon = 1;
static uint8_t pending[4096];
static size_t pending_len = 0, pending_pos = 0;
static avr_cycle_count_t request_start = 0;   // cycle the first byte of a request was taken
static int in_request = 0;

static double cycles_us(avr_cycle_count_t cycles) { return cycles * 1e6 / avr->frequency; }

static void feed_uart(void);

// The UART has room: bytes are pushed from here, as it asks (pushing them only at the main
// loop's polls would pace a 1 Mbaud request at one byte a poll).
static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xon = 1;
    feed_uart();
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)value, (void)param;
    xon = 0;
}

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq, (void)param;
    uint8_t byte = (uint8_t)value;
    if (write(pty_master, &byte, 1) != 1 && errno != EAGAIN)
        exit(0);                              // the host end is gone
    if (byte == 0 && in_request) {
        printf("reply %.3f\n", cycles_us(avr->cycle - request_start));
        fflush(stdout);
        in_request = 0;
    }
}

static avr_irq_t *uart_input;

static void feed_uart(void)
{
    if (pending_pos >= pending_len) {
        ssize_t n = read(pty_master, pending, sizeof pending);
        pending_len = n > 0 ? (size_t)n : 0;
        pending_pos = 0;
    }
    while (xon && pending_pos < pending_len) {
        uint8_t byte = pending[pending_pos++];
        if (!in_request && byte != 0) {
            in_request = 1;
            request_start = avr->cycle;
        }
        avr_raise_irq(uart_input, byte);
    }
}

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    uint32_t freq = 16000000;
    if (argc < 2) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--freq HZ]\n", argv[0]);
        return 2;
    }
    for (int i = 2; i < argc; ++i)
        if (strcmp(argv[i], "--freq") == 0 && i + 1 < argc)
            freq = (uint32_t)strtoul(argv[++i], NULL, 10);
    elf_firmware_t firmware;
    memset(&firmware, 0, sizeof firmware);
    if (elf_read_firmware(argv[1], &firmware) != 0) {
        fprintf(stderr, "rig_simavr: cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        fprintf(stderr, "rig_simavr: no atmega2560 in this simavr\n");
        return 2;
    }
    avr_init(avr);
    firmware.frequency = freq;
    avr_load_firmware(avr, &firmware);
    avr->frequency = freq;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);   // raw bytes, no idle sleep
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_output, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xoff, NULL);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 2), 1);   // E-stop released

    pty_master = host_open_pty("rig_simavr");

    const avr_cycle_count_t chunk = freq / 10000;   // 100 us of simulated time between polls
    double start = wall_s();
    for (;;) {
        avr_cycle_count_t until = avr->cycle + chunk;
        while (avr->cycle < until) {
            int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "rig_simavr: the firmware stopped (state %d)\n", state);
                return 1;
            }
        }
        feed_uart();
        double ahead = (double)avr->cycle / freq - (wall_s() - start);
        if (ahead > 2e-4)
            usleep((useconds_t)(ahead * 1e6));
    }
}
