# make [run] [LAYERED_LIB_DIR=...]: builds build/caller (C++17) against liblayered.a
ROOT            := ../..
LAYERED_LIB_DIR ?= $(ROOT)/target/release
CXX             ?= c++
BUILD           ?= build
CXXFLAGS        := -std=c++17 -O2 -Wall -Wextra -Werror -pedantic
LIBS            := $(LAYERED_LIB_DIR)/liblayered.a -lpthread -ldl -lm -lrt -lutil -lgcc_s

$(BUILD)/caller: caller.cpp $(ROOT)/include/layered.h $(LAYERED_LIB_DIR)/liblayered.a
	mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -I$(ROOT)/include caller.cpp -o $@ $(LIBS)

run: $(BUILD)/caller
	./$(BUILD)/caller

clean:
	rm -rf $(BUILD)

.PHONY: run clean
