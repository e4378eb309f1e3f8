// Host build: the AVR hardware watchdog does nothing (a hung host process is killed instead).
#ifndef RIG_HOST_WDT_H
#define RIG_HOST_WDT_H
#define WDTO_120MS 3
static inline void wdt_enable(int) {}
static inline void wdt_disable(void) {}
static inline void wdt_reset(void) {}
#endif
