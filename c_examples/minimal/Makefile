# make [run] [LAYERED_LIB_DIR=...]: builds build/minimal against liblayered.a
ROOT            := ../..
LAYERED_LIB_DIR ?= $(ROOT)/target/release
CC              ?= cc
BUILD           ?= build
CFLAGS          := -std=c99 -O2 -Wall -Wextra -Werror -pedantic
LIBS            := $(LAYERED_LIB_DIR)/liblayered.a -lpthread -ldl -lm -lrt -lutil -lgcc_s

$(BUILD)/minimal: minimal.c $(ROOT)/include/layered.h $(LAYERED_LIB_DIR)/liblayered.a
	mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -I$(ROOT)/include minimal.c -o $@ $(LIBS)

run: $(BUILD)/minimal
	./$(BUILD)/minimal

clean:
	rm -rf $(BUILD)

.PHONY: run clean
