# skintouch: `make demo` and `make test` do all the set-up on a fresh machine.
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= out/demo
ENGINE := $(VENV)/.engine-built
RUST_SOURCES := $(shell find src -name '*.rs') Cargo.toml Cargo.lock pyproject.toml

.PHONY: help install demo demo-bodies demo-string demo-cesium figures bench fuzz test test-rust test-python lint format clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 14

$(VENV)/.deps-installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $@

$(ENGINE): $(VENV)/.deps-installed $(RUST_SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release --quiet
	touch $@

install: $(ENGINE) ## create .venv, install pinned tools and build the engine (release)

demo: install ## build the hand example, simulate it, print where the layers are
	@mkdir -p $(OUT)
	$(PY) examples/build_hand_press.py $(OUT) --quiet
	$(VENV)/bin/skintouch simulate $(OUT)/hand_press.usda -o $(OUT)/hand_press_touch.usdc --root $(OUT)/hand_press_touched.usda --material
	@echo
	@echo "layer:      $(OUT)/hand_press_touch.usdc   (sublayer it over the shot)"
	@echo "root layer: $(OUT)/hand_press_touched.usda (sublayers [layer, shot])"
	@echo "view:       PXR_PLUGINPATH_NAME=$$($(VENV)/bin/skintouch plugin-path) usdview $(OUT)/hand_press_touched.usda"
	@$(MAKE) --no-print-directory demo-bodies
	@$(MAKE) --no-print-directory demo-string
	@$(MAKE) --no-print-directory demo-cesium

demo-bodies: install ## two elastic bodies: the index fingertip presses a soft ball, both dent
	@mkdir -p $(OUT)
	$(PY) examples/build_soft_ball_press.py $(OUT) --quiet
	$(VENV)/bin/skintouch simulate $(OUT)/soft_ball_press.usda -o $(OUT)/soft_ball_press_touch.usdc --root $(OUT)/soft_ball_press_touched.usda
	@echo "root layer: $(OUT)/soft_ball_press_touched.usda (both meshes dented)"

demo-string: install ## a guitar string, thinner than the faces, pressed 3 mm into the fingertip
	@mkdir -p $(OUT)
	$(PY) examples/build_string_press.py $(OUT) --quiet
	$(VENV)/bin/skintouch simulate $(OUT)/string_press.usda -o $(OUT)/string_press_touch.usdc --root $(OUT)/string_press_touched.usda
	@echo "root layer: $(OUT)/string_press_touched.usda (the skin wraps under the string)"

demo-cesium: install ## a real third-party character (Cesium Man, CC-BY 4.0): a ball dents his chest as he walks
	@mkdir -p $(OUT)
	$(PY) examples/build_cesium_press.py $(OUT) --quiet
	$(VENV)/bin/skintouch simulate $(OUT)/cesium_press.usda -o $(OUT)/cesium_press_touch.usdc --root $(OUT)/cesium_press_touched.usda
	@echo "layer:      $(OUT)/cesium_press_touch.usdc"
	@echo "root layer: $(OUT)/cesium_press_touched.usda (Cesium Man, donated by Cesium for glTF testing, CC-BY 4.0)"

figures: demo ## re-render the README pictures (docs/images) from the demo's result
	@mkdir -p $(OUT)/dent_only
	$(PY) examples/build_hand_press.py $(OUT)/dent_only --quiet --no-color
	$(VENV)/bin/skintouch simulate $(OUT)/dent_only/hand_press.usda -o $(OUT)/dent_only/touch.usdc --root $(OUT)/dent_only/touched.usda
	$(PY) examples/render_before_after.py $(OUT)/dent_only/hand_press.usda $(OUT)/dent_only/touched.usda docs/images/dent_before_after.png --frame 18 --false-color
	$(PY) examples/render.py $(OUT)/hand_press_touched.usda docs/images/hand_press_frames.png --frame 1 10 18 30 40
	$(PY) examples/make_elasticity_texture.py --preview docs/images/hand_elasticity.png
	$(PY) examples/render_color_strip.py $(OUT)/hand_press_touched.usda docs/images/color_strip.png --frames 20 31 37 44 --labels contact hold fade return
	$(PY) examples/render_before_after.py $(OUT)/soft_ball_press.usda $(OUT)/soft_ball_press_touched.usda docs/images/two_bodies.png --frame 20 --false-color --elevation 85 --zoom 1.6
	$(PY) examples/build_deep_press.py $(OUT)/deep
	$(VENV)/bin/skintouch simulate $(OUT)/deep/deep_press.usda -o $(OUT)/deep/touch.usdc --root $(OUT)/deep/touched.usda
	$(PY) examples/render_section.py $(OUT)/deep/deep_press.usda $(OUT)/deep/touched.usda docs/images/deep_press_section.png --mesh /World/Pad --frames 13 17 22 32
	$(PY) examples/render_before_after.py $(OUT)/cesium_press.usda $(OUT)/cesium_press_touched.usda docs/images/cesium_press.png --frame 22 --false-color --target -0.03 0.96 0.1 --eye 0.42 1.22 0.82
	$(PY) examples/render_section.py $(OUT)/string_press.usda $(OUT)/string_press_touched.usda docs/images/string_press_section.png --mesh /Hand/Geom --across /String --span 0.02 --frames 11 14 20 31

bench: install ## speed/accuracy table per scene and preset (docs/images/tradeoff.png), criterion, memory, deforming colliders
	$(PY) benches/tradeoff.py --large
	cargo bench --quiet --bench engine
	cargo bench --quiet --bench memory
	cargo bench --quiet --bench collider

FUZZ_SECONDS ?= 600
FUZZ_TARGET ?= engine
fuzz: ## run the fuzzer FUZZ_TARGET (engine, or bodies: two elastic bodies) for FUZZ_SECONDS on nightly (fuzz/rust-toolchain.toml; new inputs go to out/fuzz-corpus/FUZZ_TARGET)
	command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
	mkdir -p out/fuzz-corpus/$(FUZZ_TARGET)
	cd fuzz && cargo fuzz run $(FUZZ_TARGET) ../out/fuzz-corpus/$(FUZZ_TARGET) corpus/$(FUZZ_TARGET) -- -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -timeout=10

test: install lint test-rust test-python ## lint, cargo tests and pytest (everything CI runs)

test-rust: ## cargo tests of the engine
	cargo test --quiet

test-python: install ## pytest on real usd-core stages
	$(PY) -m pytest -q

lint: $(ENGINE) ## cargo fmt/clippy, ruff and the stub check, warnings are errors
	cargo fmt --check
	cargo clippy --quiet --all-targets --features python -- -D warnings
	$(VENV)/bin/ruff check python tests examples benches
	$(VENV)/bin/ruff format --check python tests examples benches
	cd python && $(abspath $(PY)) -m mypy.stubtest skintouch._engine

format: $(VENV)/.deps-installed ## apply cargo fmt and ruff format
	cargo fmt
	$(VENV)/bin/ruff format python tests examples benches

clean: ## remove build outputs and the venv
	rm -rf target $(VENV) out
