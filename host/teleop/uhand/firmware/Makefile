# The uHand firmware for the Arduino Uno (ATmega328P at 16 MHz), without the Arduino core.
#   make                 builds $(BUILD)/uhand.elf and $(BUILD)/uhand.hex and prints their size
#   make flash PORT=/dev/ttyACM0   writes uhand.hex through the Uno's bootloader (avrdude)
# Debian packages: gcc-avr, avr-libc, binutils-avr (and avrdude for flashing).

MCU    ?= atmega328p
F_CPU  ?= 16000000UL
BUILD  ?= build
PORT   ?= /dev/ttyACM0
CONFIG ?=

CC      = avr-gcc
OBJCOPY = avr-objcopy
SIZE    = avr-size
CFLAGS  = -mmcu=$(MCU) -Os -DF_CPU=$(F_CPU) -std=c99 -Wall -Wextra -Werror \
          -ffunction-sections -fdata-sections $(CONFIG)
LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections

# Portable sources (also built for the host by build.rs) and the AVR platform.
PORTABLE = protocol.c app.c pca9685.c ring.c
AVR      = main_avr.c uart_avr.c twi_avr.c time_avr.c
OBJS     = $(addprefix $(BUILD)/,$(PORTABLE:.c=.o) $(AVR:.c=.o))
HEADERS  = $(wildcard *.h)

all: $(BUILD)/uhand.hex size

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/%.o: %.c $(HEADERS) Makefile | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/uhand.elf: $(OBJS)
	$(CC) $(LDFLAGS) $(OBJS) -o $@

$(BUILD)/uhand.hex: $(BUILD)/uhand.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/uhand.elf
	$(SIZE) -A $<

flash: $(BUILD)/uhand.hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -U flash:w:$(BUILD)/uhand.hex

clean:
	rm -rf $(BUILD)

.PHONY: all size flash clean
