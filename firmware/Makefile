# The onboard rule-set runtime (C99). Targets:
#   host      build/animat_fw_host and build/libanimat_fw.so (learning and the GA built in:
#             LEARN=-DAFW_LEARNING=1 -DAFW_GA=1; LEARN= builds them frozen)
#   sanitize  the same with AddressSanitizer and UBSan, in build/asan/
#   cortex-m4 src/ for a Cortex-M4 (arm-none-eabi-gcc) into build/m4/libanimat_fw.a
#   test      the C unit tests (build/test_afw), run
#   clean
# Run from anywhere: make -C firmware host

ARM_CC ?= arm-none-eabi-gcc
ARM_AR ?= arm-none-eabi-ar
ARM_SIZE ?= arm-none-eabi-size
ARM_NM ?= arm-none-eabi-nm

WARN := -std=c99 -Wall -Wextra -Werror -Wconversion -ffp-contract=off
# the host builds learn (AFW_LEARNING) with the GA (AFW_GA); `make host LEARN=` builds
# them frozen, LEARN=-DAFW_LEARNING=1 without the GA
LEARN ?= -DAFW_LEARNING=1 -DAFW_GA=1
CFLAGS_HOST := $(WARN) -O2 -fPIC $(LEARN)
ASAN := -fsanitize=address,undefined -fno-omit-frame-pointer -g
M4FLAGS := -mcpu=cortex-m4 -mthumb -Os -ffunction-sections -fdata-sections $(WARN)
# extra -D overrides (AFW_MAX_CLASSIFIERS=..., AFW_LEARNING=1, AFW_LEARN_CLASSIFIERS=...,
# AFW_LEARN_RULE_BYTES=...); the Cortex-M4 targets build frozen unless DEFS has AFW_LEARNING=1
DEFS ?=

SRC := $(wildcard src/*.c)
HDR := include/animat_fw.h src/afw_internal.h
INC := -Iinclude -Isrc
B ?= build

.PHONY: host sanitize cortex-m4 cortex-m4-size qemu node test clean
.DEFAULT_GOAL := host

host: $(B)/animat_fw_host $(B)/libanimat_fw.so

$(B)/libanimat_fw.so: $(SRC) $(HDR)
	@mkdir -p $(B)
	$(CC) $(CFLAGS_HOST) $(DEFS) $(INC) -shared -o $@ $(SRC)

$(B)/animat_fw_host: host/main.c $(SRC) $(HDR)
	@mkdir -p $(B)
	$(CC) $(CFLAGS_HOST) $(DEFS) $(INC) -o $@ host/main.c $(SRC)

sanitize: $(B)/asan/animat_fw_host $(B)/asan/libanimat_fw.so

$(B)/asan/libanimat_fw.so: $(SRC) $(HDR)
	@mkdir -p $(B)/asan
	$(CC) $(CFLAGS_HOST) $(ASAN) $(DEFS) $(INC) -shared -o $@ $(SRC)

$(B)/asan/animat_fw_host: host/main.c $(SRC) $(HDR)
	@mkdir -p $(B)/asan
	$(CC) $(CFLAGS_HOST) $(ASAN) $(DEFS) $(INC) -o $@ host/main.c $(SRC)

$(B)/test_afw: tests/test_afw.c $(SRC) $(HDR)
	@mkdir -p $(B)
	$(CC) $(CFLAGS_HOST) $(ASAN) $(DEFS) $(INC) -o $@ tests/test_afw.c $(SRC)

test: $(B)/test_afw
	$(B)/test_afw

cortex-m4:
	@command -v $(ARM_CC) >/dev/null 2>&1 || { \
	  echo "cortex-m4: $(ARM_CC) not found; install the GNU Arm Embedded toolchain (arm-none-eabi-gcc) or set ARM_CC=..." >&2; \
	  exit 2; }
	@mkdir -p $(B)/m4
	@set -e; objs=""; for f in $(SRC); do \
	  o=$(B)/m4/$$(basename $$f .c).o; \
	  echo "$(ARM_CC) $(M4FLAGS) $(DEFS) $(INC) -c $$f -o $$o"; \
	  $(ARM_CC) $(M4FLAGS) $(DEFS) $(INC) -c $$f -o $$o; objs="$$objs $$o"; done; \
	  rm -f $(B)/m4/libanimat_fw.a; $(ARM_AR) rcs $(B)/m4/libanimat_fw.a $$objs; \
	  $(ARM_SIZE) $$objs

clean:
	rm -rf $(B)

# Flash and RAM of a firmware running one rule set (IMAGE=rules.bin; size the runtime with
# DEFS=-DAFW_MAX_CLASSIFIERS=N): links target/probe.c with the image as a const array and
# prints one JSON line {"text", "data", "bss", "runtime"} (bytes; text = flash: code,
# constants and the image; runtime = sizeof(afw_runtime) on the target).
cortex-m4-size:
	@command -v $(ARM_CC) >/dev/null 2>&1 || { \
	  echo "cortex-m4-size: $(ARM_CC) not found; install gcc-arm-none-eabi and libnewlib-arm-none-eabi" >&2; \
	  exit 2; }
	@test -n "$(IMAGE)" || { echo "cortex-m4-size: give IMAGE=rules.bin" >&2; exit 2; }
	@mkdir -p $(B)/m4
	@{ echo '#include <stdint.h>'; \
	  echo 'const uint8_t afw_image[] __attribute__((aligned(8))) = {'; \
	  od -An -v -tu1 "$(IMAGE)" | sed 's/  */,/g; s/^,//; s/$$/,/'; \
	  echo '};'; \
	  echo "const uint32_t afw_image_len = (uint32_t)sizeof afw_image;"; } > $(B)/m4/image.c
	@$(ARM_CC) $(M4FLAGS) $(DEFS) $(INC) -Wl,--gc-sections --specs=nano.specs --specs=nosys.specs \
	  -o $(B)/m4/probe.elf target/probe.c $(B)/m4/image.c $(SRC)
	@$(ARM_SIZE) $(B)/m4/probe.elf | awk 'NR==2 {printf "{\"text\": %d, \"data\": %d, \"bss\": %d, ", $$1, $$2, $$3}'
	@$(ARM_NM) -S -t d $(B)/m4/probe.elf | awk '$$4 == "afw_rt" {printf "\"runtime\": %d}\n", $$2 + 0}'

# The host program for QEMU's mps2-an386 (Cortex-M4) with semihosting for its files,
# stdin and stdout: the same program and line format as build/animat_fw_host, run with
#   qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
#     -semihosting-config enable=on,target=native,arg=animat_fw_host,arg=RULES.bin \
#     -kernel build/m4/animat_fw_host.elf < LINES
QEMU_FLAGS := -mcpu=cortex-m4 -mthumb -O2 -std=c99 -Wall -Wextra -Werror -Wconversion -ffp-contract=off
qemu: $(B)/m4/animat_fw_host.elf

$(B)/m4/animat_fw_host.elf: host/main.c target/qemu_start.c target/mps2.ld $(SRC) $(HDR)
	@command -v $(ARM_CC) >/dev/null 2>&1 || { \
	  echo "qemu: $(ARM_CC) not found; install gcc-arm-none-eabi and libnewlib-arm-none-eabi" >&2; \
	  exit 2; }
	@mkdir -p $(B)/m4
	$(ARM_CC) $(QEMU_FLAGS) $(DEFS) -DMAX_IMAGE='(1u << 20)' $(INC) --specs=rdimon.specs \
	  -T target/mps2.ld -Wl,--gc-sections -o $@ target/qemu_start.c host/main.c $(SRC)

# The node loop skeleton (node/afw_node.c) and the frame packing that cantools generates
# from the DBC into build/gen/ (robot.c, robot.h): build/libanimat_fw_node.so for the tests.
# PYTHON is a Python with cantools (the repository's .venv when there is one).
PYTHON ?= $(if $(wildcard ../.venv/bin/python),../.venv/bin/python,python3)
GEN := $(B)/gen
node: $(B)/libanimat_fw_node.so

$(GEN)/robot.c $(GEN)/robot.h: ../sim2real/robot.dbc
	@mkdir -p $(GEN)
	$(PYTHON) -m cantools generate_c_source $< -o $(GEN)

$(B)/libanimat_fw_node.so: node/afw_node.c node/afw_node.h $(GEN)/robot.c $(GEN)/robot.h $(SRC) $(HDR)
	$(CC) $(CFLAGS_HOST) $(DEFS) $(INC) -Inode -I$(GEN) -shared -o $@ node/afw_node.c $(GEN)/robot.c $(SRC)
