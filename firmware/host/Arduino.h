// A small stub of the Arduino API for compiling the rig sketch on the host (RIG_HOST_BUILD): the
// pins are a table driven by the plant model (host_rig.cpp), Serial is a pty, the clock is the
// wall clock, advanced by the command's dt in lockstep. Only what ccpp_rig.ino uses.
#ifndef RIG_HOST_ARDUINO_H
#define RIG_HOST_ARDUINO_H

#include <stddef.h>
#include <stdint.h>

#define HIGH 1
#define LOW 0
#define INPUT 0
#define OUTPUT 1
#define INPUT_PULLUP 2
#define CHANGE 1
#define A0 54
#define A1 55
#define A2 56

void pinMode(uint8_t pin, uint8_t mode);
void digitalWrite(uint8_t pin, uint8_t value);
int digitalRead(uint8_t pin);
void analogWrite(uint8_t pin, int duty);
int analogRead(uint8_t pin);
uint32_t micros(void);
uint32_t millis(void);
void noInterrupts(void);
void interrupts(void);
void attachInterrupt(uint8_t interrupt, void (*isr)(void), int mode);
uint8_t digitalPinToInterrupt(uint8_t pin);

class HostSerial {
public:
    void begin(uint32_t baud);
    int available(void);
    int read(void);
    size_t write(const uint8_t *data, size_t n);
};
extern HostSerial Serial;

// Timer registers the sketch configures; Timer1's compare value over its top is the duty of the
// amplifier reference's PWM (host_rig.cpp), the others have no effect on the host.
extern volatile uint8_t TCCR1A, TCCR1B, TCCR3A, TCCR3B, TIMSK3;
extern volatile uint16_t OCR1A, ICR1, OCR3A;
#define COM1A1 7
#define WGM11 1
#define WGM12 3
#define WGM13 4
#define CS10 0
#define WGM32 3
#define CS31 1
#define OCIE3A 1

#define ISR(vector) extern "C" void vector(void)
extern "C" void TIMER3_COMPA_vect(void);

// The plant side of the host build (host_rig.cpp).
#define RIG_WATCHDOG_MILLIS host_wall_millis
#define HOST_SLICE_US 10000UL       // plant slice in lockstep, as the emulator's PLANT_SLICE
uint32_t host_wall_millis(void);
bool host_lockstep_enabled(void);
void host_run_plant(uint32_t dt_us);
void host_reset_plant(void);
void host_wire(uint8_t enable, uint8_t direction, uint8_t v_ref_pwm, const uint8_t step[3],
               const uint8_t dir[3], const uint8_t pot[3], const uint8_t hall[3]);

#endif
