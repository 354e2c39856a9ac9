# pneutune C99 core: the library, its shared objects for the Python binding, and its tests.
#
#   make -C embedded all     shared libraries for the Python binding (double and float builds)
#   make -C embedded check   the C tests three ways: plain, under ASan+UBSan, and with -DPT_REAL_FLOAT (the
#                            vectors and the calling contract); a symbol audit of the core (no globals, no
#                            libc beyond the allowed headers); the precision guard (link-guard)
#   make -C embedded stack   stack bytes per function (gcc -fstack-usage)
#   make -C embedded analyze gcc -fanalyzer over the library sources, both precisions (the top `make lint` runs it)
#   make -C embedded target-m4  the core (float) and the firmware example cross-compiled for Cortex-M4F, warning-free
#   make -C embedded check-m4   the vector tests and the firmware example under QEMU (mps2-an386), compared with the
#                               host float build; then the figures: flash/RAM per module, stack, instructions per step
#   make -C embedded clean
#
# The physics twin (issue 16) is two more files, include/pt_rig.h and src/pt_rig.c (double only, it is a
# simulation model); src/pt_rig_ffi.c adds its flat entry points for pneutune.rig.c_path
# (build/libpneutune_rig.so). `check` also builds the twin's smoke test plainly and under ASan+UBSan and
# audits its object like the core's.
#
# The core is one public header, include/pneutune.h, and one file per group (CORE_SRC; as CMSIS-DSP is laid out),
# with src/pt_internal.h the helpers they share; src/pt_ffi.c only adds to the shared library: flat entry points
# for the Python binding and the benchmark loop (it is not part of what a firmware project drops in).

CC      ?= cc
CSTD    := -std=c99 -pedantic -Wall -Wextra -Werror -Wshadow -Wdouble-promotion -Wvla -Wstrict-prototypes \
           -Wmissing-prototypes -Wcast-qual
OPT     ?= -O3
# No -ffast-math: the C core must round exactly as the Python reference does (IEEE 754, no reassociation).
# -ffp-contract=off: no fused multiply-add either, for the same reason (gcc contracts by default otherwise).
FPFLAGS := -ffp-contract=off
CFLAGS_CORE := $(CSTD) $(OPT) $(FPFLAGS) -Iinclude
# Tests pass pt_real (float in the float build) to double helpers; that promotion is intended there.
CSTD_TEST := $(filter-out -Wdouble-promotion,$(CSTD))
CFLAGS_TEST := $(CSTD_TEST) $(OPT) $(FPFLAGS) -Iinclude
SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

B       := build
# One file per group: version and status names; valve map (eqs. 1-3); polynomials (LU, Diophantine eq. 15,
# conditioning, Schur test); the estimator (RLS); the self-tuner; the friction compensation; the supervisor;
# the self-tuner's fine positioning at rest and its friction observer (issue 22).
# (Also listed in setup.py and pneutune/embedded/_ffi.py CORE_SOURCES; tests/embedded checks the three agree.)
CORE_SRC := src/pt_util.c src/pt_valves.c src/pt_poly.c src/pt_rls.c src/pt_str.c src/pt_friction.c \
            src/pt_supervisor.c src/pt_fine.c src/pt_observer.c src/pt_pulse.c
CORE    := include/pneutune.h src/pt_internal.h $(CORE_SRC)
TESTSRC := tests/test_pneutune.c tests/vectors.h src/pt_config_fields.h
VECTORS := $(wildcard tests/vectors/*.csv)

.PHONY: all check clean target-m4 check-m4 figures-m4 tools-m4 example-host test-plain test-asan test-float test-contract test-rig test-loop audit audit-rig audit-loop link-guard stack analyze

RIG     := include/pt_rig.h src/pt_rig.c include/pneutune.h
# The whole closed loop in C (issue 27): the twin, the core's controllers, the valve map and the sensors for a run of
# n samples (double only, like the twin); src/pt_loop_ffi.c is its flat entry point for pneutune.embedded.loop.
LOOP    := include/pt_loop.h src/pt_loop.c $(RIG) $(CORE)
LOOPSRC := $(CORE_SRC) src/pt_rig.c src/pt_loop.c

all: $(B)/libpneutune.so $(B)/libpneutune_f32.so $(B)/libpneutune_rig.so $(B)/libpneutune_loop.so

$(B):
	mkdir -p $(B)

# Shared libraries for the Python binding (cffi ABI mode: no compiler at import time).
FFI     := src/pt_ffi.c src/pt_config_fields.h
$(B)/libpneutune.so: $(CORE) $(FFI) | $(B)
	$(CC) $(CFLAGS_CORE) -fPIC -shared -o $@ $(CORE_SRC) src/pt_ffi.c -lm

$(B)/libpneutune_f32.so: $(CORE) $(FFI) | $(B)
	$(CC) $(CFLAGS_CORE) -DPT_REAL_FLOAT -fPIC -shared -o $@ $(CORE_SRC) src/pt_ffi.c -lm

$(B)/libpneutune_rig.so: $(RIG) src/pt_rig_ffi.c | $(B)
	$(CC) $(CFLAGS_CORE) -fPIC -shared -o $@ src/pt_rig.c src/pt_rig_ffi.c -lm

$(B)/libpneutune_loop.so: $(LOOP) src/pt_loop_ffi.c | $(B)
	$(CC) $(CFLAGS_CORE) -fPIC -fno-semantic-interposition -fno-math-errno -shared -o $@ $(LOOPSRC) src/pt_loop_ffi.c -lm

# Test runners: the same test source, three builds.
$(B)/test_plain: $(CORE) $(TESTSRC) | $(B)
	$(CC) $(CFLAGS_TEST) -o $@ $(CORE_SRC) tests/test_pneutune.c -lm

$(B)/test_asan: $(CORE) $(TESTSRC) | $(B)
	$(CC) $(CSTD_TEST) -O1 -g $(FPFLAGS) $(SAN) -Iinclude -o $@ $(CORE_SRC) tests/test_pneutune.c -lm

$(B)/test_float: $(CORE) $(TESTSRC) | $(B)
	$(CC) $(CFLAGS_TEST) -DPT_REAL_FLOAT -o $@ $(CORE_SRC) tests/test_pneutune.c -lm

# The calling contract (NULL checks, every status, outputs untouched on error), the same three builds.
$(B)/contract_plain: $(CORE) tests/test_contract.c | $(B)
	$(CC) $(CFLAGS_TEST) -o $@ $(CORE_SRC) tests/test_contract.c -lm

$(B)/contract_asan: $(CORE) tests/test_contract.c | $(B)
	$(CC) $(CSTD_TEST) -O1 -g $(FPFLAGS) $(SAN) -Iinclude -o $@ $(CORE_SRC) tests/test_contract.c -lm

$(B)/contract_float: $(CORE) tests/test_contract.c | $(B)
	$(CC) $(CFLAGS_TEST) -DPT_REAL_FLOAT -o $@ $(CORE_SRC) tests/test_contract.c -lm

test-contract: $(B)/contract_plain $(B)/contract_asan $(B)/contract_float
	./$(B)/contract_plain
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(B)/contract_asan
	./$(B)/contract_float

# The precision guard: a caller of one precision links against its own build and fails against the other.
link-guard: $(B)/pneutune.o $(B)/pneutune_f32.o
	@$(CC) $(CFLAGS_TEST) -c -o $(B)/guard_double.o tests/link_guard.c
	@$(CC) $(CFLAGS_TEST) -DPT_REAL_FLOAT -c -o $(B)/guard_float.o tests/link_guard.c
	@$(CC) -o $(B)/guard_ok $(B)/guard_double.o $(B)/pneutune.o -lm && ./$(B)/guard_ok
	@$(CC) -o $(B)/guard_ok_f32 $(B)/guard_float.o $(B)/pneutune_f32.o -lm && ./$(B)/guard_ok_f32
	@if $(CC) -o $(B)/guard_bad $(B)/guard_double.o $(B)/pneutune_f32.o -lm 2>/dev/null; then \
	  echo "link-guard: a double caller linked against the float build"; exit 1; fi
	@if $(CC) -o $(B)/guard_bad $(B)/guard_float.o $(B)/pneutune.o -lm 2>/dev/null; then \
	  echo "link-guard: a float caller linked against the double build"; exit 1; fi
	@$(CC) -o $(B)/guard_both $(B)/guard_double.o $(B)/pneutune.o $(B)/pneutune_f32.o -lm
	@echo "link-guard: each precision links only against its own build (both builds link into one program)"

# The core's objects linked into one relocatable object (ld -r), for the symbol audit and the link guard: what a
# firmware project links, its undefined symbols the core's calls outside itself.
$(B)/pneutune.o: $(CORE) | $(B)
	$(CC) $(CFLAGS_CORE) -r -nostdlib -o $@ $(CORE_SRC)

$(B)/pneutune_f32.o: $(CORE) | $(B)
	$(CC) $(CFLAGS_CORE) -DPT_REAL_FLOAT -r -nostdlib -o $@ $(CORE_SRC)

$(B)/pt_rig.o: $(RIG) | $(B)
	$(CC) $(CFLAGS_CORE) -c -o $@ src/pt_rig.c

$(B)/test_rig: $(RIG) tests/test_rig.c | $(B)
	$(CC) $(CFLAGS_TEST) -o $@ src/pt_rig.c tests/test_rig.c -lm

$(B)/test_rig_asan: $(RIG) tests/test_rig.c | $(B)
	$(CC) $(CSTD_TEST) -O1 -g $(FPFLAGS) $(SAN) -Iinclude -o $@ src/pt_rig.c tests/test_rig.c -lm

test-rig: $(B)/test_rig $(B)/test_rig_asan
	./$(B)/test_rig
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(B)/test_rig_asan

# The closed loop's tests (its calling contract, a run split in two = the run whole, the delay, the laws), plainly and
# under ASan+UBSan, through the flat entry point too.
$(B)/test_loop: $(LOOP) src/pt_loop_ffi.c tests/test_loop.c | $(B)
	$(CC) $(CFLAGS_TEST) -o $@ $(LOOPSRC) src/pt_loop_ffi.c tests/test_loop.c -lm

$(B)/test_loop_asan: $(LOOP) src/pt_loop_ffi.c tests/test_loop.c | $(B)
	$(CC) $(CSTD_TEST) -O1 -g $(FPFLAGS) $(SAN) -Iinclude -o $@ $(LOOPSRC) src/pt_loop_ffi.c tests/test_loop.c -lm

test-loop: $(B)/test_loop $(B)/test_loop_asan
	./$(B)/test_loop
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(B)/test_loop_asan

$(B)/pt_loop.o: $(LOOP) | $(B)
	$(CC) $(CFLAGS_CORE) -c -o $@ src/pt_loop.c

# The loop calls the core and the twin, and only <math.h> beyond them.
ALLOWED_UNDEF_LOOP = $(ALLOWED_UNDEF) pt_str_start pt_str_observe pt_str_step_preview pt_str_step_preview_n \
                      pt_str_estimate pt_held_balance_kpa pt_str_gap pt_str_end_approach \
                      pt_valve_clip pt_valve_map pt_rig_advance pt_rig_setpoint_pa_abs pt_rig_channel_read
audit-loop: $(B)/pt_loop.o
	@bad=$$(nm $< | awk '$$2 ~ /^[BbDdCcGgSs]$$/ {print $$3}'); \
	  if [ -n "$$bad" ]; then echo "audit: $< has writable globals: $$bad"; exit 1; fi; \
	  for s in $$(nm -u $< | awk '{print $$2}'); do \
	    case " $(ALLOWED_UNDEF_LOOP) " in *" $$s "*) ;; *) echo "audit: $< calls $$s (not allowed)"; exit 1;; esac; \
	  done
	@bad=$$(grep -hE '^[[:space:]]*#[[:space:]]*include' include/pt_loop.h src/pt_loop.c | grep -vE '<(math|string|stddef|stdint)\.h>|"(pneutune|pt_rig|pt_loop)\.h"'); \
	  if [ -n "$$bad" ]; then echo "audit: forbidden include: $$bad"; exit 1; fi
	@echo "audit: the loop has no writable globals, undefined symbols within the core's, the twin's and {$(ALLOWED_UNDEF)}"

test-plain: $(B)/test_plain
	./$(B)/test_plain tests/vectors

test-asan: $(B)/test_asan
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 ./$(B)/test_asan tests/vectors

test-float: $(B)/test_float
	./$(B)/test_float tests/vectors

# The issue's constraints, checked on the object file rather than trusted:
#  - no globals: no symbols in .data/.bss/common (const tables in .rodata are allowed);
#  - nothing from libc beyond <math.h> and <string.h>: every undefined symbol is in the allow-list;
#  - the core includes only <math.h>, <string.h>, <stddef.h>, <stdint.h>.
# log, logf: fine positioning (pt_fine.c) fits ln(move) as Python does (math.log), issue 22
ALLOWED_UNDEF := fabs fabsf sqrt sqrtf log logf memset memcpy memmove
audit: $(B)/pneutune.o $(B)/pneutune_f32.o
	@for o in $^; do \
	  bad=$$(nm $$o | awk '$$2 ~ /^[BbDdCcGgSs]$$/ {print $$3}'); \
	  if [ -n "$$bad" ]; then echo "audit: $$o has writable globals: $$bad"; exit 1; fi; \
	  for s in $$(nm -u $$o | awk '{print $$2}'); do \
	    case " $(ALLOWED_UNDEF) " in *" $$s "*) ;; *) echo "audit: $$o calls $$s (not allowed)"; exit 1;; esac; \
	  done; \
	done
	@bad=$$(grep -hE '^[[:space:]]*#[[:space:]]*include' $(CORE) | grep -vE '<(math|string|stddef|stdint)\.h>|"(pneutune|pt_internal)\.h"'); \
	  if [ -n "$$bad" ]; then echo "audit: forbidden include: $$bad"; exit 1; fi
	@echo "audit: no writable globals, undefined symbols within {$(ALLOWED_UNDEF)}, includes allowed"

# The twin may also call the <math.h> functions of its right-hand side and the ADC's rounding.
ALLOWED_UNDEF_RIG := $(ALLOWED_UNDEF) tanh exp nearbyint ldexp
audit-rig: $(B)/pt_rig.o
	@bad=$$(nm $< | awk '$$2 ~ /^[BbDdCcGgSs]$$/ {print $$3}'); \
	  if [ -n "$$bad" ]; then echo "audit: $< has writable globals: $$bad"; exit 1; fi; \
	  for s in $$(nm -u $< | awk '{print $$2}'); do \
	    case " $(ALLOWED_UNDEF_RIG) " in *" $$s "*) ;; *) echo "audit: $< calls $$s (not allowed)"; exit 1;; esac; \
	  done
	@bad=$$(grep -hE '^[[:space:]]*#[[:space:]]*include' $(RIG) | grep -vE '<(math|string|stddef|stdint)\.h>|"(pneutune|pt_rig)\.h"'); \
	  if [ -n "$$bad" ]; then echo "audit: forbidden include: $$bad"; exit 1; fi
	@echo "audit: twin has no writable globals, undefined symbols within {$(ALLOWED_UNDEF_RIG)}"

check: audit link-guard test-plain test-asan test-float test-contract audit-rig test-rig audit-loop test-loop

# Static analysis (issue 13): gcc's -fanalyzer (gcc >= 10) follows the paths through every function of the library
# -- the core, its FFI, the twin and the firmware example's tick, in both precisions -- for NULL dereferences,
# use of uninitialised values, out-of-bounds accesses and leaks; any finding is an error. -O0: optimisation would
# remove code before the analyser sees it (a leaked malloc vanishes at -O1). It only reads: nothing is written
# (-o /dev/null).
ANALYZE_SRC := $(CORE_SRC) src/pt_ffi.c src/pt_rig.c src/pt_rig_ffi.c examples/fw_tick.c
# The loop is double only (pt_loop.h refuses the float build).
ANALYZE_LOOP := src/pt_loop.c src/pt_loop_ffi.c
analyze:
	@for f in $(ANALYZE_SRC); do for v in "" "-DPT_REAL_FLOAT"; do \
	  $(CC) $(CSTD) -O0 $(FPFLAGS) -fanalyzer -Werror -Iinclude -Iexamples $$v -c -o /dev/null $$f || exit 1; \
	done; done
	@for f in $(ANALYZE_LOOP); do \
	  $(CC) $(CSTD) -O0 $(FPFLAGS) -fanalyzer -Werror -Iinclude -c -o /dev/null $$f || exit 1; \
	done
	@echo "analyze: gcc -fanalyzer finds nothing in $(ANALYZE_SRC) (double and float) and $(ANALYZE_LOOP) (double)"

# Stack use per function (gcc -fstack-usage), both precisions, and the worst chain of the calls README.md names
# (tools/callgraph_stack.py on gcc's call graph, -fcallgraph-info=su): the figures in README.md.
stack: | $(B)
	@for v in "" "-DPT_REAL_FLOAT"; do \
	  rm -f $(B)/stack_*.su $(B)/stack_*.ci; \
	  for f in $(CORE_SRC); do \
	    $(CC) $(CFLAGS_CORE) $$v -fstack-usage -fcallgraph-info=su -c -o $(B)/stack_$$(basename $$f .c).o $$f || exit 1; \
	  done; \
	  echo "== stack bytes per function $${v:-(double)}" && \
	  cat $(B)/stack_*.su | sort -t"$$(printf '\t')" -k2 -nr | awk -F'\t' '{split($$1, a, ":"); printf "  %-34s %6s\n", a[4], $$2}'; \
	  sfx=$${v:+_f32}; \
	  echo "== worst stack $${v:-(double)} (frames along gcc's deepest call chain)" && \
	  python3 tools/callgraph_stack.py $(B)/stack_*.ci -- pt_str_step$$sfx pt_str_init$$sfx pt_diophantine_solve$$sfx || exit 1; \
	done

# ------------------------------------------------------------------------------------------------------------
# Cortex-M4F (issue 28): Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm.
# The core is built as it is, float (-DPT_REAL_FLOAT), with the host's warning set and rounding flags. The images
# are bare metal for QEMU's mps2-an386 (target/m4: vector table, reset, linker script) with newlib's semihosting
# (rdimon): printf and the vector files' fopen go through QEMU to the host. -nostartfiles: target/m4/startup.c is
# the start-up (it enables the FPU before any float instruction).
ARM_CC   ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
QEMU_ARM ?= qemu-system-arm
M4_ARCH  := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
M4_OPT   ?= -O2
# One build directory per optimisation level (`make check-m4 M4_OPT=-Os` does not reuse -O2's objects).
M4       := $(B)/m4/$(patsubst -%,%,$(M4_OPT))
M4_FLAGS := $(M4_OPT) $(FPFLAGS) $(M4_ARCH) -DPT_REAL_FLOAT -ffunction-sections -fdata-sections -Iinclude -Iexamples
M4_LD    := $(M4_ARCH) --specs=rdimon.specs -nostartfiles -Ttarget/m4/mps2_an386.ld -Wl,--gc-sections
M4_START := target/m4/startup.c
# Every QEMU run is bounded: a hung image is killed (timeout's exit 124), and the run fails.  The bound is per run
# (`make check-m4 QEMU_TIMEOUT_S=1800` on a slow or loaded machine): 900 s, 3x the 300 s that a machine shared by
# several builds overran; an image that hangs never ends, so any finite bound still fails it.
QEMU_TIMEOUT_S ?= 900
QEMU_RUN := timeout $(QEMU_TIMEOUT_S) $(QEMU_ARM) -M mps2-an386 -nographic -monitor none -serial none -semihosting \
            -semihosting-config enable=on,target=native -kernel
# in a failed run's message (shell, $$rc the run's exit status): exit 124 is timeout's kill
QEMU_TIMED_OUT = $$( [ $$rc -eq 124 ] && echo ": killed after QEMU_TIMEOUT_S = $(QEMU_TIMEOUT_S) s")
EXAMPLE  := examples/fw_tick.h examples/fw_tick.c
TWIN_SRC := examples/twin_loop.c examples/fw_tick.c $(CORE_SRC) src/pt_rig.c

tools-m4:
	@for t in $(ARM_CC) $(ARM_SIZE) $(QEMU_ARM); do command -v $$t >/dev/null 2>&1 || { \
	  echo "check-m4: $$t not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)"; \
	  exit 1; }; done
	@[ -f "$$($(ARM_CC) $(M4_ARCH) -print-file-name=rdimon.specs)" ] || { \
	  echo "check-m4: newlib's rdimon.specs not found (apt-get install libnewlib-arm-none-eabi)"; exit 1; }

$(M4):
	mkdir -p $@

# The objects a firmware project links: the core's files and the example's tick, each with its stack figures and
# call graph; pneutune.o is the core's objects in one (ld -r), the module whose size the figures give.
M4_CORE_OBJ := $(patsubst src/%.c,$(M4)/core/%.o,$(CORE_SRC))
$(M4)/core:
	mkdir -p $@

$(M4)/core/%.o: src/%.c include/pneutune.h src/pt_internal.h | $(M4)/core
	$(ARM_CC) $(CSTD) $(M4_FLAGS) -fstack-usage -fcallgraph-info=su -c -o $@ $<

$(M4)/pneutune.o: $(M4_CORE_OBJ)
	$(ARM_CC) $(M4_ARCH) -r -nostdlib -o $@ $(M4_CORE_OBJ)

$(M4)/fw_tick.o: $(EXAMPLE) include/pneutune.h | $(M4)
	$(ARM_CC) $(CSTD) $(M4_FLAGS) -fstack-usage -fcallgraph-info=su -c -o $@ examples/fw_tick.c

# The vector tests: the host's test source as it is (float build, the same 1e-4 tolerance). -Wno-format for the
# test harness alone: it prints uint32_t with %u, and newlib's uint32_t is `long unsigned` (both 32 bit here).
$(M4)/test_float.elf: $(CORE) $(TESTSRC) $(M4_START) target/m4/mps2_an386.ld | $(M4)
	$(ARM_CC) $(CSTD_TEST) -Wno-format $(M4_FLAGS) $(M4_LD) -o $@ $(M4_START) $(CORE_SRC) tests/test_pneutune.c -lm

# The firmware example closed around the twin (double, soft-float on the M4: a simulation, not firmware).
$(M4)/twin_loop.elf: $(TWIN_SRC) $(EXAMPLE) $(RIG) $(M4_START) | $(M4)
	$(ARM_CC) $(CSTD_TEST) $(M4_FLAGS) $(M4_LD) -o $@ $(M4_START) $(TWIN_SRC) -lm

# Instructions and stack of one pt_str_step (target/m4/cycles.c).
$(M4)/cycles.elf: $(CORE) target/m4/cycles.c $(M4_START) | $(M4)
	$(ARM_CC) $(CSTD_TEST) $(M4_FLAGS) $(M4_LD) -o $@ $(M4_START) $(CORE_SRC) target/m4/cycles.c -lm

# A whole firmware image: the port template (SysTick timer, the board's ADC/DAC left as stubs), the example's tick
# and the core, no semihosting, no printf (newlib-nano for memset/memcpy/sqrtf): its size is a firmware's footprint.
$(M4)/fw_image.elf: examples/port_template.c $(EXAMPLE) $(CORE) $(M4_START) target/m4/mps2_an386.ld | $(M4)
	$(ARM_CC) $(CSTD) $(M4_FLAGS) -DFW_BARE_IMAGE $(M4_ARCH) -nostartfiles --specs=nano.specs --specs=nosys.specs \
	  -Ttarget/m4/mps2_an386.ld -Wl,--gc-sections -o $@ $(M4_START) examples/port_template.c examples/fw_tick.c \
	  $(CORE_SRC) -lm

# The same example on the host (float core, double twin): the trace the target's is compared with.
$(B)/twin_loop_host: $(TWIN_SRC) $(EXAMPLE) $(RIG) | $(B)
	$(CC) $(CSTD_TEST) $(OPT) $(FPFLAGS) -DPT_REAL_FLOAT -Iinclude -Iexamples -o $@ $(TWIN_SRC) -lm

$(B)/twin_loop_asan: $(TWIN_SRC) $(EXAMPLE) $(RIG) | $(B)
	$(CC) $(CSTD_TEST) -O1 -g $(FPFLAGS) $(SAN) -DPT_REAL_FLOAT -Iinclude -Iexamples -o $@ $(TWIN_SRC) -lm

# The example on the host, plainly and under ASan+UBSan (tests/embedded/test_target_m4.py runs both).
example-host: $(B)/twin_loop_host $(B)/twin_loop_asan

target-m4: tools-m4 $(M4)/pneutune.o $(M4)/fw_tick.o $(M4)/fw_image.elf $(M4)/test_float.elf $(M4)/test_vectors.elf \
           $(M4)/twin_loop.elf $(M4)/cycles.elf
	@echo "target-m4: core, example and test images built for Cortex-M4F ($(M4_ARCH), float, $(M4_OPT))"

# A QEMU run is a file target: its output is kept only when the run passed (written to .tmp, moved on success),
# so a second `make check-m4` (the pytest's, after `make test`'s) compares without running QEMU again.
$(M4)/test_float.out: $(M4)/test_float.elf $(VECTORS)
	@echo "== vector tests on the Cortex-M4F model (QEMU mps2-an386, float)"
	@$(QEMU_RUN) $< > $@.tmp 2>&1; rc=$$?; cat $@.tmp; \
	  if [ $$rc -ne 0 ] || ! grep -q '^all checks passed' $@.tmp; then \
	    echo "check-m4: the vector tests failed on the target (exit $$rc$(QEMU_TIMED_OUT))"; exit 1; fi; mv $@.tmp $@

# The vector reader past the heap: str_steps.csv VT_COPIES times over (the case numbers of copy k shifted by k x
# the cases of a copy), whole more than the target's 16 MB of PSRAM; tests/test_vectors.c reads it one case at a
# time under QEMU (its arguments through semihosting) and checks every copy reads back the same.
VT_COPIES := 3
VT_LONG   := $(B)/vectors_long
$(VT_LONG)/str_steps.csv: tests/vectors/str_steps.csv
	@mkdir -p $(@D)
	@for k in $$(seq 1 $(VT_COPIES)); do cat $<; done | awk -F, -v OFS=, \
	  '/^#/ { if (!k) print; next } /^case,/ { if (k++ == 0) print; shift = (k - 1) * n; next } \
	   { if (k == 1 && $$1 + 1 > n) n = $$1 + 1; $$1 += shift; print }' > $@.tmp && mv $@.tmp $@

$(M4)/test_vectors.elf: tests/test_vectors.c tests/vectors.h $(M4_START) target/m4/mps2_an386.ld | $(M4)
	$(ARM_CC) $(CSTD_TEST) -Wno-format $(M4_FLAGS) $(M4_LD) -o $@ $(M4_START) tests/test_vectors.c -lm

$(M4)/test_vectors.out: $(M4)/test_vectors.elf $(VT_LONG)/str_steps.csv
	@echo "== the vector reader on $(VT_COPIES) x str_steps.csv under QEMU (one case at a time)"
	@timeout $(QEMU_TIMEOUT_S) $(QEMU_ARM) -M mps2-an386 -nographic -monitor none -serial none -semihosting -semihosting-config \
	  enable=on,target=native,arg=test_vectors,arg=$(VT_LONG),arg=str_steps.csv,arg=$(VT_COPIES) -kernel $< \
	  > $@.tmp 2>&1; rc=$$?; cat $@.tmp; \
	  if [ $$rc -ne 0 ] || ! grep -q '^test_vectors: ok' $@.tmp; then \
	    echo "check-m4: the vector reader failed on the target (exit $$rc$(QEMU_TIMED_OUT))"; exit 1; fi; mv $@.tmp $@

$(M4)/twin_loop.out: $(M4)/twin_loop.elf
	@$(QEMU_RUN) $< > $@.tmp 2>&1; rc=$$?; \
	  if [ $$rc -ne 0 ] || ! grep -q '^twin_loop: done' $@.tmp; then \
	    tail -5 $@.tmp; echo "check-m4: the firmware example failed on the target (exit $$rc$(QEMU_TIMED_OUT))"; exit 1; fi; mv $@.tmp $@

# -icount shift=0: QEMU's virtual clock advances 1 ns per instruction, so SysTick counts instructions.
$(M4)/cycles.out: $(M4)/cycles.elf
	@$(QEMU_RUN) $< -icount shift=0 > $@.tmp 2>&1; rc=$$?; \
	  if [ $$rc -ne 0 ]; then cat $@.tmp; echo "check-m4: the instruction count failed (exit $$rc$(QEMU_TIMED_OUT))"; exit 1; fi; \
	  mv $@.tmp $@

$(B)/test_float_host.out: $(B)/test_float $(VECTORS)
	@./$< tests/vectors > $@.tmp 2>&1 && mv $@.tmp $@ || { cat $@.tmp; exit 1; }

$(B)/twin_loop_host.out: $(B)/twin_loop_host
	@./$< > $@.tmp 2>&1 && mv $@.tmp $@ || { cat $@.tmp; exit 1; }

# The vectors under QEMU beside the host float build's run (both must pass the same 1e-4 tolerance over the same
# comparisons; the max |C - Py| per file of both is printed); the example against the twin, host and target traces
# compared sample by sample; then the figures.
check-m4: target-m4 $(M4)/test_float.out $(M4)/test_vectors.out $(B)/test_float_host.out $(M4)/twin_loop.out \
          $(B)/twin_loop_host.out
	@cat $(M4)/test_vectors.out
	@echo "== vector tests: Cortex-M4F (QEMU) against the host float build"
	@python3 tools/compare_m4.py vectors $(B)/test_float_host.out $(M4)/test_float.out
	@echo "== the firmware example (examples/) against the C twin: target under QEMU vs host, float"
	@python3 tools/compare_m4.py twin $(B)/twin_loop_host.out $(M4)/twin_loop.out
	@$(MAKE) --no-print-directory figures-m4

# The figures embedded/README.md states: flash/RAM per module, stack (static call graph and painted), instructions.
figures-m4: $(M4)/pneutune.o $(M4)/fw_tick.o $(M4)/fw_image.elf $(M4)/cycles.out
	@echo "== arm-none-eabi-size per module and of the whole firmware image (bytes; text = flash, data + bss = RAM;"
	@echo "   $(M4_OPT); the image links only what the tick calls: --gc-sections)"
	@$(ARM_SIZE) $(M4)/pneutune.o $(M4)/fw_tick.o $(M4)/fw_image.elf
	@echo "== worst stack (static: -fstack-usage frames along -fcallgraph-info's deepest chain)"
	@python3 tools/callgraph_stack.py $(M4_CORE_OBJ:.o=.ci) $(M4)/fw_tick.ci -- pt_str_step_f32 pt_str_init_f32 \
	  pt_valve_map_f32 pt_supervisor_check_measurement_f32 pt_supervisor_check_estimate_f32 fw_tick
	@echo "== instructions per pt_str_step (QEMU -icount shift=0, SysTick; instructions, not cycles)"
	@cat $(M4)/cycles.out

clean:
	rm -rf $(B)
