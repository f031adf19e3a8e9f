# Build the APM 2.5 board firmware and the simavr host that runs it.
#
#   make -C firmware            firmware .elf and .hex, then the size report
#   make -C firmware simhost    the firmware-in-the-loop host (build/simhost)
#   make -C firmware flash PORT=/dev/ttyACM0    write the .hex to a real board (avrdude)
#   make -C firmware clean
#
# Needs Debian's gcc-avr, avr-libc, arduino-core-avr (and for the host: gcc, libsimavr-dev).
# The MAVLink C headers are generated here from rovlink/dialect/rov.xml; they are never
# edited by hand and never committed.

# The MAVLink generator needs a Python with pymavlink and lxml: PYTHON=... if given, else the
# project's .venv (tools/run.sh makes it), else python3 if it has them.
ifeq ($(origin PYTHON),undefined)
PYTHON := $(firstword $(foreach p,$(wildcard $(abspath ../.venv/bin/python)) python3,\
            $(shell $(p) -c "import pymavlink, lxml" >/dev/null 2>&1 && echo $(p))))
endif
ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
SIMAVR_INC ?= /usr/include/simavr
PORT ?= /dev/ttyACM0

BUILD := build
NAME := rov_board
# `make V=1` shows every command; by default one short line per step.
ifeq ($(V),1)
Q :=
say := @true
else
Q := @
say := @echo
endif
MCU := atmega2560
F_CPU := 16000000L
# Flash left for the program: 256 KiB less the 8 KiB stk500v2 bootloader (boards.txt:
# mega.menu.cpu.atmega2560.upload.maximum_size).
FLASH_BYTES := 253952
RAM_BYTES := 8192

CORE_DIR := $(ARDUINO_DIR)/cores/arduino
VARIANT_DIR := $(ARDUINO_DIR)/variants/mega
SPI_DIR := $(ARDUINO_DIR)/libraries/SPI/src
WIRE_DIR := $(ARDUINO_DIR)/libraries/Wire/src
MAVLINK_DIR := $(BUILD)/mavlink

CC := avr-gcc
CXX := avr-g++
AR := avr-ar
OBJCOPY := avr-objcopy
SIZE := avr-size

# The same defines and flags as the Arduino IDE's platform.txt for a Mega 2560, except:
# bigger serial buffers (one loop's frames must fit, see src/board_config.h).
DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 \
        -DARDUINO_ARCH_AVR -DSERIAL_RX_BUFFER_SIZE=256 -DSERIAL_TX_BUFFER_SIZE=256
INCS := -I$(CORE_DIR) -I$(VARIANT_DIR) -I$(SPI_DIR) -I$(WIRE_DIR) -I$(WIRE_DIR)/utility
OPT := -g -Os -ffunction-sections -fdata-sections -MMD -MP
CFLAGS := $(OPT) -std=gnu11 $(DEFS) $(INCS)
CXXFLAGS := $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics $(DEFS) $(INCS)
# avr-gcc 5.4's C++ front end leaves __STDC_VERSION__ undefined and WString.cpp needs it.
CORE_CXXFLAGS := $(CXXFLAGS) -fpermissive -w -D__STDC_VERSION__=199901L
CORE_CFLAGS := $(CFLAGS) -w
SRC_CXXFLAGS := $(CXXFLAGS) -Wall -Wextra -I$(MAVLINK_DIR) -Isrc
LDFLAGS := -mmcu=$(MCU) -Os -Wl,--gc-sections

CORE_SRCS := $(wildcard $(CORE_DIR)/*.c $(CORE_DIR)/*.cpp $(CORE_DIR)/*.S) \
             $(SPI_DIR)/SPI.cpp $(WIRE_DIR)/Wire.cpp $(WIRE_DIR)/utility/twi.c
CORE_OBJS := $(addprefix $(BUILD)/core/,$(addsuffix .o,$(notdir $(CORE_SRCS))))
SRCS := $(wildcard src/*.cpp)
OBJS := $(patsubst src/%.cpp,$(BUILD)/src/%.o,$(SRCS))
MAVLINK_STAMP := $(MAVLINK_DIR)/rov/mavlink.h

SIMHOST_SRCS := $(wildcard simhost/*.c)
SIMHOST_HDRS := $(wildcard simhost/*.h) src/board_pins.h src/board_config.h

.PHONY: all simhost size flash clean

all: $(BUILD)/$(NAME).hex size

simhost: $(BUILD)/simhost

# ---- MAVLink headers from the dialect ------------------------------------------------------
$(MAVLINK_STAMP): ../rovlink/dialect/rov.xml ../rovlink/protocol.py
	@rm -rf $(MAVLINK_DIR).tmp
	$(say) "  MAVGEN  $(MAVLINK_DIR) (from rovlink/dialect/rov.xml)"
	@test -n "$(PYTHON)" || { echo "make -C firmware: no Python with pymavlink and lxml to generate the MAVLink headers: run 'bash tools/run.sh test' first (it makes .venv), or pass PYTHON=/path/to/python" >&2; exit 1; }
	$(Q)PYTHONPATH=$(abspath ..) $(PYTHON) -m rovlink.protocol C $(MAVLINK_DIR).tmp
	@rm -rf $(MAVLINK_DIR) && mv $(MAVLINK_DIR).tmp $(MAVLINK_DIR)

# ---- Arduino core, SPI and Wire, as one library ---------------------------------------------
vpath %.c $(CORE_DIR) $(WIRE_DIR)/utility
vpath %.cpp $(CORE_DIR) $(SPI_DIR) $(WIRE_DIR)
vpath %.S $(CORE_DIR)

$(BUILD)/core/%.c.o: %.c | $(BUILD)/core
	$(say) "  CC      core/$(notdir $<)"
	$(Q)$(CC) -c $(CORE_CFLAGS) $< -o $@
$(BUILD)/core/%.cpp.o: %.cpp | $(BUILD)/core
	$(say) "  CXX     core/$(notdir $<)"
	$(Q)$(CXX) -c $(CORE_CXXFLAGS) $< -o $@
$(BUILD)/core/%.S.o: %.S | $(BUILD)/core
	$(say) "  AS      core/$(notdir $<)"
	$(Q)$(CC) -c -x assembler-with-cpp $(CORE_CFLAGS) $< -o $@

$(BUILD)/libcore.a: $(CORE_OBJS)
	@rm -f $@
	$(say) "  AR      $@"
	$(Q)$(AR) rcs $@ $^

# ---- the firmware ---------------------------------------------------------------------------
$(BUILD)/src/%.o: src/%.cpp $(MAVLINK_STAMP) | $(BUILD)/src
	$(say) "  CXX     $<"
	$(Q)$(CXX) -c $(SRC_CXXFLAGS) $< -o $@

$(BUILD)/$(NAME).elf: $(OBJS) $(BUILD)/libcore.a
	$(say) "  LD      $@"
	$(Q)$(CXX) $(LDFLAGS) -o $@ $(OBJS) $(BUILD)/libcore.a -lm

$(BUILD)/$(NAME).hex: $(BUILD)/$(NAME).elf
	$(say) "  HEX     $@"
	$(Q)$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = code + initialised data; static RAM = initialised + zeroed data (the stack and the
# heap share what is left).
size: $(BUILD)/$(NAME).elf
	@$(SIZE) -A $< | awk -v flash=$(FLASH_BYTES) -v ram=$(RAM_BYTES) ' \
	    $$1 == ".text" { text = $$2 } $$1 == ".data" { data = $$2 } \
	    $$1 == ".bss" { bss = $$2 } $$1 == ".noinit" { noinit = $$2 } \
	    END { f = text + data; r = data + bss + noinit; \
	          printf "size: flash %d of %d bytes (%.1f %%, %d free), ", f, flash, 100 * f / flash, flash - f; \
	          printf "static RAM %d of %d bytes (%.1f %%, %d free for stack)\n", r, ram, 100 * r / ram, ram - r }'

# ---- the simavr host ------------------------------------------------------------------------
$(BUILD)/simhost: $(SIMHOST_SRCS) $(SIMHOST_HDRS) | $(BUILD)
	$(say) "  CC      $@ (simavr host)"
	$(Q)gcc -std=gnu11 -O2 -g -Wall -Wextra -I$(SIMAVR_INC) -Isrc -o $@ $(SIMHOST_SRCS) -lsimavr -lm

# ---- a real board ---------------------------------------------------------------------------
# APM 2.x boards carry the stk500v2 bootloader at 115200 baud on the USB port.
flash: $(BUILD)/$(NAME).hex
	avrdude -p atmega2560 -c stk500v2 -P $(PORT) -b 115200 -D -U flash:w:$<:i

$(BUILD) $(BUILD)/core $(BUILD)/src:
	$(Q)mkdir -p $@

clean:
	rm -rf $(BUILD)

-include $(CORE_OBJS:.o=.d) $(OBJS:.o=.d)
