# taut: the two set-up commands (INTERFACE.md): `make run` and `make test`.
BUILD ?= build
JOBS  ?= $(shell nproc 2>/dev/null || echo 2)
SCENE ?= hanging_cloth

.PHONY: deps test-deps configure build run test bench install clean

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

bench: build
	@./$(BUILD)/bench/taut_bench_solvers

install: build
	@cmake --install $(BUILD)

clean:
	@rm -rf $(BUILD) out
