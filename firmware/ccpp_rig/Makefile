# Build the sketch for the Arduino Mega 2560 with Debian's arduino-mk
# (apt-get install arduino-mk gcc-avr avr-libc arduino-core-avr):  make -C firmware/ccpp_rig
# OBJDIR=... puts the build elsewhere (tests/test_firmware_avr.py does); RIG_FLAGS=-DNAME=VALUE
# passes build options (RIG_SERIAL_BAUD: the UART's rate, 1000000 by default). Debian's Arduino core
# (1.8.x with avr-libc 2.0) uses DECIMAL_DIG, which its avr-libc does not define: the workaround
# below passes the compiler's own __DECIMAL_DIG__ (a problem of the core, not of the sketch).
ARDUINO_DIR ?= /usr/share/arduino
BOARD_TAG = mega
BOARD_SUB = atmega2560
OBJDIR ?= $(CURDIR)/build-mega-atmega2560
CPPFLAGS += -DDECIMAL_DIG=__DECIMAL_DIG__ $(RIG_FLAGS)
include /usr/share/arduino/Arduino.mk
