# kincal: the two set-up commands are `make demo` and `make test`.
BUILD_DIR ?= build
# CI services set CI=true: there the preset dev makes warnings errors; a user's build (the preset
# default) shows them without failing on a warning a newer compiler adds.
ifeq ($(CI),true)
PRESET    ?= dev
endif
PRESET    ?= default
JOBS      ?= 2
# make fuzz: seconds per harness, and which harnesses (fuzz/run.sh).
FUZZ_SECONDS ?= 180
FUZZ_TARGETS ?= lvm session config touches hdf5

.PHONY: all deps configure build demo test bench asan fuzz clean

all: build

deps:
	@./scripts/install-deps.sh

configure: deps
	@cmake --preset $(PRESET) >/dev/null

build: configure
	@cmake --build --preset $(PRESET) -j$(JOBS)

# The main job on the shipped sample data: builds the command line and the shipped plugins only
# (the build preset demo), not the test programs.
demo: configure
	@cmake --build --preset demo -j$(JOBS)
	@./scripts/demo.sh $(BUILD_DIR)

# The whole test suite.
test: build
	@ctest --preset $(PRESET) -j$(JOBS)

bench: deps
	@cmake --preset bench >/dev/null && cmake --build --preset bench -j$(JOBS) && ./scripts/bench.sh build-bench

# kincal batch as a Slurm job array on a real single-node Slurm on loopback (the test starts and
# stops its own munged, slurmctld and slurmd); installs slurm-wlm and munge when missing.
.PHONY: test-slurm
test-slurm: build
	@./scripts/install-deps.sh --slurm
	@./tests/slurm/test_slurm.sh $(BUILD_DIR)

asan: deps
	@cmake --preset asan >/dev/null && cmake --build --preset asan -j$(JOBS) && ctest --preset asan -j$(JOBS)

# CI's share of make asan (the whole suite does not fit in CI's time): the core library, the HDF5
# module and the unit tests of the readers and writers (the .lvm/CSV reader and its parts, the
# safe output file, the result tree, the bounded input reads) under ASan + UBSan + LSan.
ASAN_CI_TESTS ?= test_lvm test_lvm_parts test_output_file test_results test_inputs
.PHONY: asan-ci
asan-ci: deps
	@cmake --preset asan >/dev/null && cmake --build --preset asan -j$(JOBS) --target kincal_hdf5 $(ASAN_CI_TESTS) && \
	  ctest --preset asan -j$(JOBS) -R "^($$(echo $(ASAN_CI_TESTS) | tr ' ' '|'))$$"

# The libFuzzer harnesses (clang-14, ASan + UBSan): built, then each run FUZZ_SECONDS in turn.
fuzz:
	@./scripts/install-deps.sh fuzz
	@cmake --preset fuzz >/dev/null && cmake --build --preset fuzz -j$(JOBS) && ./fuzz/run.sh build-fuzz $(FUZZ_SECONDS) $(FUZZ_TARGETS)

clean:
	rm -rf $(BUILD_DIR) build-asan build-bench build-fuzz
