# taut: the two set-up commands (INTERFACE.md): `make run` and `make test`.
BUILD ?= build
JOBS  ?= $(shell nproc 2>/dev/null || echo 2)
SCENE ?= hanging_cloth

.PHONY: deps test-deps configure build run test test-sanitize test-sanitize-ci test-fuzz bench install clean

deps:
	@./scripts/install-deps.sh

test-deps:
	@./scripts/install-deps.sh --test

configure: deps
	@if [ ! -f $(BUILD)/build.ninja ]; then \
	  cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release; fi

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

run: build
	@./$(BUILD)/taut run $(SCENE) --out out/$(SCENE) --stats out/$(SCENE)/stats.json
	@./$(BUILD)/taut render out/$(SCENE) --video mp4
	@echo "frames: out/$(SCENE)/frame_*.obj"
	@echo "stats:  out/$(SCENE)/stats.json"
	@echo "picture: $$(ls out/$(SCENE)/render/frame_*.png | tail -n 1)"
	@echo "video:  $$(ls -t out/$(SCENE)/*.mp4 | head -n 1)"

test: test-deps build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

# ASan + UBSan (docs/reliability.md, "Sanitizers"): clang 14 (its ASan + UBSan build of the
# tree takes a fraction of GCC's CPU time), -O1 with line tables, every finding fatal, in its own
# build directory. Runs the GoogleTest suite and the no-allocation check; the shell tests of the
# command line, rendering, formats and Python stay in `make test` (label shell: they run the
# Release binary hundreds of times). SANITIZE_SOURCES: build taut_tests from these test sources
# only (CMake TAUT_TEST_SOURCES; default all); SANITIZE_TESTS: a ctest regex (default all);
# SANITIZE_FUZZ=ON: the libFuzzer harnesses too, over the same instrumented library, and their
# corpora replayed (as `make test-fuzz` does in its own build). Each test may take up to an
# hour (ctest's default limit is 25 minutes): under the sanitizers the thread-count check of
# every scheme, Schemes.BitIdenticalForAnyThreadCount, took 29 minutes (docs/reliability.md).
SANITIZE_BUILD   ?= build-sanitize
SANITIZE_CXX     ?= clang++-14
SANITIZE_SOURCES ?=
SANITIZE_TESTS   ?= .
SANITIZE_EXCLUDE ?=
SANITIZE_FUZZ    ?= OFF
SANITIZE_TARGETS ?= taut_tests taut_no_allocation_test
test-sanitize: test-deps
	@if [ ! -f $(SANITIZE_BUILD)/build.ninja ]; then \
	  cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=$(SANITIZE_CXX) -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DTAUT_SANITIZE=ON -DTAUT_FUZZ=$(SANITIZE_FUZZ) \
	    -DTAUT_BUILD_BENCH=OFF -DTAUT_BUILD_PYTHON=OFF "-DTAUT_TEST_SOURCES=$(SANITIZE_SOURCES)"; fi
	@cmake --build $(SANITIZE_BUILD) -j $(JOBS) --target $(SANITIZE_TARGETS) $(if $(filter ON,$(SANITIZE_FUZZ)),taut_fuzzers)
	@cd $(SANITIZE_BUILD) && \
	  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
	  LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure -j $(JOBS) --timeout 3600 --label-exclude shell -R '$(SANITIZE_TESTS)' $(if $(SANITIZE_EXCLUDE),-E '$(SANITIZE_EXCLUDE)')

# The sanitizer tier sized for CI (.ci/run; docs/reliability.md, "Time"): the whole library
# instrumented; of the GoogleTest sources those of the lane kernels (the element table's
# finite-difference checks, test_element_table.cpp, 108 s of CPU, and test_tet.cpp are left out
# to keep .ci/run within 25 minutes; `make test-sanitize` runs them), the readers (OBJ, Gmsh,
# TetGen, and Gmsh's tetrahedralisation), scene parsing and model building, checkpoints, and
# every solver stepped and restarted on a small scene (test_pipeline), adaptive substeps; and the fuzz harnesses'
# corpora replayed over the same build. Left out: no_allocation_in_step (267 s of CPU under
# ASan, every solver x scheme; in `make test-sanitize`).
SANITIZE_CI_SOURCES = elements/test_lanes.cpp;io/test_obj.cpp;io/test_tet_mesh.cpp;scene/test_scene.cpp;io/test_checkpoint.cpp;solvers/test_pipeline.cpp;solvers/test_adaptive_substeps.cpp
test-sanitize-ci:
	@$(MAKE) --no-print-directory test-sanitize SANITIZE_BUILD=build-sanitize-ci 'SANITIZE_SOURCES=$(SANITIZE_CI_SOURCES)' \
	  SANITIZE_FUZZ=ON SANITIZE_TARGETS=taut_tests 'SANITIZE_EXCLUDE=^no_allocation_in_step$$$$'

# libFuzzer harnesses of the readers (fuzz/, docs/reliability.md): built with clang in their own
# directory, the readers with ASan + UBSan and coverage instrumentation (the rest of the library
# they link, uninstrumented at -O0: fuzz/CMakeLists.txt), then every input kept in
# fuzz/corpus/<harness>/ replayed once (-runs=0): a crash, leak or UB report fails the test.
# Fuzz for new inputs with fuzz/run.sh HARNESS SECONDS.
FUZZ_BUILD ?= build-fuzz
FUZZ_CXX   ?= clang++-14
test-fuzz: test-deps
	@if [ ! -f $(FUZZ_BUILD)/build.ninja ]; then \
	  cmake -S . -B $(FUZZ_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=$(FUZZ_CXX) -DCMAKE_BUILD_TYPE=Debug \
	    -DCMAKE_CXX_FLAGS_DEBUG="-O0" -DTAUT_FUZZ=ON -DTAUT_BUILD_TESTS=OFF -DTAUT_BUILD_APPS=OFF \
	    -DTAUT_BUILD_BENCH=OFF -DTAUT_BUILD_PYTHON=OFF; fi
	@cmake --build $(FUZZ_BUILD) -j $(JOBS) --target taut_fuzzers
	@cd $(FUZZ_BUILD) && ctest --output-on-failure -j $(JOBS) -L fuzz

bench: build
	@./$(BUILD)/bench/taut_bench_solvers

install: build
	@cmake --install $(BUILD)

clean:
	@rm -rf $(BUILD) out
