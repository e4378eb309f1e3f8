// Host build: ISR() and the interrupt switches are in Arduino.h.
