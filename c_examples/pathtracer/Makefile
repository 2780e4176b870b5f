# The Embree host. `make` builds build/pathtracer against ../../target/release/liblayered.a
# (run `cargo build --release` first); `make SAN=1` builds build-san/pathtracer with
# AddressSanitizer and UndefinedBehaviorSanitizer; `make SAN=thread` builds build-tsan/pathtracer
# with ThreadSanitizer.
#
#   make [SAN=1|SAN=thread] [LAYERED_LIB_DIR=/path/to/dir/with/liblayered.a] [CC=...]
#
# Needs Debian's libembree-dev (Embree 3) and libstb-dev.

ROOT            := ../..
LAYERED_LIB_DIR ?= $(ROOT)/target/release
CC              ?= cc
WARN            := -Wall -Wextra -Werror -Wshadow -Wno-unused-function
CPPFLAGS        := -I$(ROOT)/include -I/usr/include/embree3
STD             := -std=c11

ifeq ($(SAN),1)
BUILD   ?= build-san
OPT     := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined
else ifeq ($(SAN),thread)
BUILD   ?= build-tsan
OPT     := -O1 -g -fno-omit-frame-pointer -fsanitize=thread
else
BUILD   ?= build
OPT     := -O2 -g
endif

ifneq ($(MAKECMDGOALS),clean)
ifeq ($(wildcard $(LAYERED_LIB_DIR)/liblayered.a),)
$(error missing $(LAYERED_LIB_DIR)/liblayered.a: run 'cargo build --release' in $(abspath $(ROOT)) first)
endif
endif

LIBS    := $(LAYERED_LIB_DIR)/liblayered.a -lembree3 -lpthread -ldl -lm -lrt -lutil -lgcc_s
SRCS    := main.c obj.c materials.c render.c image.c
OBJS    := $(SRCS:%.c=$(BUILD)/%.o) $(BUILD)/stb_impl.o

all: $(BUILD)/pathtracer

$(BUILD)/pathtracer: $(OBJS) $(LAYERED_LIB_DIR)/liblayered.a
	$(CC) $(OPT) -o $@ $(OBJS) $(LIBS)

$(BUILD)/%.o: %.c pt.h $(ROOT)/include/layered.h | $(BUILD)
	$(CC) $(STD) $(OPT) $(WARN) $(CPPFLAGS) -c $< -o $@

# Third-party single-header implementations: built without -Werror.
$(BUILD)/stb_impl.o: stb_impl.c | $(BUILD)
	$(CC) $(STD) $(OPT) -w -c $< -o $@

$(BUILD):
	mkdir -p $@

clean:
	rm -rf build build-san build-tsan

.PHONY: all clean
