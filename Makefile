# FMI units (2.0 and 3.0, Co-Simulation and Model Exchange) for vibration energy harvesting: build, demo, test.
#
#   make demo   build every unit into dist/*.fmu, then run the demo (out/demo/)
#   make test   build, then the Rust tests and the Python (fmpy, libcosim) tests
#
# Everything it needs is in this repository; `setup` installs libclang,
# libtbb12, the win64 and aarch64 cross-builds and their runners (wine64,
# qemu-user) with apt when missing, and the Python tools of
# tests/requirements.txt and python/harvest_sweep (editable) into $(VENV).

SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV   ?= .venv
VPY    := $(VENV)/bin/python
CARGO  ?= cargo
DIST   ?= dist
OUT    ?= out
REQUIREMENTS := tests/requirements.txt
# harvest-sweep-dask (docs/sweeps.md), installed into $(VENV) by setup.
SWEEP_PACKAGE := python/harvest_sweep
VENV_STAMP   := $(VENV)/.installed
# The rustc that cross-builds binaries/win64 and binaries/aarch64-linux
# (Debian's rustc-web, whose sysroot holds the std source of rust-web-src;
# see fmu-pack's build_cross).
CROSS_RUSTC ?= /usr/bin/rustc
# apt-get needs root: use sudo when not root.
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: help setup libclang tbb fonts chromium report-assets cross-toolchain cross-runners wine-check qemu-check dist fmus demo demo-diagnose bench bench-diagnose bench-sweep studies test test-long fuzz-long clean distclean

help:
	@echo "make demo       build the FMUs (dist/) and run the demo (out/demo/)"
	@echo "make test       build the FMUs, run cargo test and the Python tests (not the long cases)"
	@echo "make test-long  the long cases only: whole diagnoses with calibration, the Silverbox record (about 25 min after make test)"
	@echo "make fuzz-long  the parser fuzz (20,000 mutants per parser) and the leak check (5,000 cycles per unit), longer than in make test"
	@echo "make demo-diagnose  the measured-data loop on a record with an undeclared effect (out/diagnose/)"
	@echo "make bench      time the harness against fmpy, libcosim and the in-process reference"
	@echo "make bench-sweep  a 64-variant sweep on 2 cores: serial, local parallel, Dask (overhead per task)"
	@echo "make studies    the bundled design studies (harness sweep; about 70 s on 2 cores, out/studies/)"
	@echo "make bench-diagnose  time the measured-data loop on 10 s records, full vocabulary, 2 threads and 1 (out/bench_diagnose/)"
	@echo "make setup      install libclang, libtbb12, the plot font, the win64 and aarch64 cross-builds, wine64, qemu-user and chromium if missing, uPlot for report.html (npm ci), create $(VENV) with $(REQUIREMENTS) and $(SWEEP_PACKAGE)"
	@echo "make dist       package every unit under fmus/ into $(DIST)/<unit>.fmu (FMI 2.0 CS and ME; linux64, win64, aarch64-linux) and $(DIST)/fmi3/<unit>.fmu (FMI 3.0 CS and ME)"
	@echo "make wine-check every unit's win64 DLL under wine beside its linux64 binary, inputs driven, outputs compared"
	@echo "make qemu-check every unit's aarch64-linux library under qemu-aarch64 beside its linux64 binary, the same way"
	@echo "make fmus       dist, and build the harness"
	@echo "make clean      remove $(DIST)/, $(OUT)/, Python caches and cargo's target/"
	@echo "make distclean  clean, and remove $(VENV) and $(REPORT_ASSETS)/node_modules"

setup: libclang tbb fonts cross-toolchain cross-runners chromium report-assets $(VENV_STAMP)

# binaries/win64 and binaries/aarch64-linux: rustup's toolchain has no std
# for x86_64-pc-windows-gnu nor aarch64-unknown-linux-gnu and cannot download
# one without its network, so fmu-pack builds std from the source of Debian's
# rustc-web (rust-web-src), linked by mingw-w64's gcc and by the aarch64 gcc
# against the aarch64 glibc (libc6-dev-arm64-cross).
cross-toolchain:
	@if [ -x $(CROSS_RUSTC) ] && [ -d "$$($(CROSS_RUSTC) --print sysroot)/lib/rustlib/src/rust/library/std" ] && command -v x86_64-w64-mingw32-gcc >/dev/null && command -v aarch64-linux-gnu-gcc >/dev/null && [ -f /usr/aarch64-linux-gnu/include/stdlib.h ]; then \
		echo "cross: $$($(CROSS_RUSTC) --version) with its std source, mingw-w64 and the aarch64 gcc and glibc found"; \
	else \
		echo "cross: installing rustc-web, rust-web-src, gcc-mingw-w64-x86-64, gcc-aarch64-linux-gnu, libc6-dev-arm64-cross"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends rustc-web rust-web-src gcc-mingw-w64-x86-64 gcc-aarch64-linux-gnu libc6-dev-arm64-cross; \
	fi

# What runs the cross-built binaries here for the checks (scripts/cross/,
# tests/test_cross_binaries.py): wine64 (Debian puts its loader in
# /usr/lib/wine/wine64) and qemu-user's qemu-aarch64.
cross-runners:
	@if { command -v wine64 >/dev/null || [ -x /usr/lib/wine/wine64 ]; } && command -v qemu-aarch64 >/dev/null; then \
		echo "cross: wine64 and qemu-aarch64 found"; \
	else \
		echo "cross: installing wine64, qemu-user"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends wine64 qemu-user; \
	fi

# report.html inlines uPlot, pinned in $(REPORT_ASSETS)/package.json and
# package-lock.json; harness-results' build.rs reads it from node_modules.
# npm ci reinstalls exactly the lock's version (npm comes with nodejs).
REPORT_ASSETS := harness/results/report
report-assets:
	@if [ -f $(REPORT_ASSETS)/node_modules/uplot/dist/uPlot.iife.min.js ] && [ $(REPORT_ASSETS)/node_modules/.package-lock.json -nt $(REPORT_ASSETS)/package-lock.json ]; then \
		echo "report: uPlot $$(sed -n 's/.*"version": "\(.*\)".*/\1/p' $(REPORT_ASSETS)/node_modules/uplot/package.json | head -1) found in $(REPORT_ASSETS)/node_modules"; \
	else \
		command -v npm >/dev/null || { echo "report: installing npm"; $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends npm; }; \
		echo "report: npm ci --prefix $(REPORT_ASSETS) (uPlot, as package-lock.json pins it)"; \
		npm ci --prefix $(REPORT_ASSETS) --no-audit --no-fund; \
	fi

# tests/test_html_report.py loads each kind of report.html in headless Chromium.
chromium:
	@if command -v chromium >/dev/null; then \
		echo "chromium: $$(chromium --version 2>/dev/null) found"; \
	else \
		echo "chromium: installing chromium (the browser test of report.html)"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends chromium; \
	fi

# The harness's plots render text with a TrueType font (DejaVu Sans).
fonts:
	@if [ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then \
		echo "fonts: DejaVu Sans found"; \
	else \
		echo "fonts: installing fonts-dejavu-core"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y fonts-dejavu-core; \
	fi

# bindgen (through fmi-sys, clang-sys) loads libclang.so, libclang.so.N or
# libclang-N.so*; libclang-cpp.so.N (the C++ library) is not it.
libclang:
	@if find /usr/lib \( -name 'libclang.so' -o -name 'libclang.so.[0-9]*' -o -name 'libclang-[0-9]*.so*' \) -print -quit 2>/dev/null | grep -q .; then \
		echo "libclang: found under /usr/lib"; \
	else \
		echo "libclang: not found under /usr/lib, installing libclang-dev"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y libclang-dev; \
	fi

# Ecos (ecospy, tests/requirements.txt), the third FMI master of the tests,
# links against oneTBB's runtime, libtbb.so.12.
tbb:
	@if find /usr/lib \( -name 'libtbb.so.12' -o -name 'libtbb.so.12.*' \) -print -quit 2>/dev/null | grep -q .; then \
		echo "tbb: libtbb.so.12 found under /usr/lib"; \
	else \
		echo "tbb: libtbb.so.12 not found under /usr/lib, installing libtbb12"; \
		$(SUDO) apt-get update && $(SUDO) apt-get install -y libtbb12; \
	fi

# The venv is rebuilt when the requirements or the sweep package's
# pyproject.toml change (the stamp is older than them). python/harvest_sweep
# is installed editable: `$(VENV)/bin/harvest-sweep-dask` runs the tree's code.
$(VENV_STAMP): $(REQUIREMENTS) $(SWEEP_PACKAGE)/pyproject.toml
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet -r $(REQUIREMENTS)
	$(VPY) -m pip install --quiet -e $(SWEEP_PACKAGE)
	@touch $@

# The packaged units: binaries/linux64, binaries/win64 and binaries/aarch64-linux in each.
dist: setup
	$(CARGO) run --release -p fmu-pack -- --out $(DIST) --cross-rustc $(CROSS_RUSTC)

# Every unit's binaries/win64 DLL stepped under wine, and its
# binaries/aarch64-linux library under qemu-aarch64, by a C driver that drives
# every Real input, beside its binaries/linux64 library stepped natively by
# the same driver; every Real output compared (scripts/cross/cross_check.py).
# make test runs the same checks (tests/test_cross_binaries.py).
wine-check: dist
	$(VPY) scripts/cross/cross_check.py --platform win64 --dist $(DIST)

qemu-check: dist
	$(VPY) scripts/cross/cross_check.py --platform aarch64-linux --dist $(DIST)

# The units and the harness binary (target/release/harness).
fmus: dist
	$(CARGO) build --release -p harness

# The default coupled scenario: Lafarge's speed bump with the storage circuit.
# Prints the figures beside the seed's and the energy ledger per unit; writes
# out/demo/{results.csv,summary.json,signals.png,ledger.png}, and the road
# unit's profiles through fmpy (out/demo/road_profiles.{csv,png}).
demo: fmus
	target/release/harness run scenarios/speed_bump_storage.toml --out $(OUT)/demo
	$(VPY) scripts/demo_road.py --fmu $(DIST)/road.fmu --out $(OUT)/demo

# The measured-data loop on a record with an effect the scenario does not
# declare: strut friction (150 N) on the speed bump, 2 % noise. The loop is not
# told which effect it is. Report, calibrated scenario and plot in out/diagnose/.
demo-diagnose: fmus
	$(VPY) scripts/make_record.py --scenario scenarios/speed_bump.toml --set suspension.f_coulomb=150 --stop 1.5 --noise 0.02 --drive road.y --measure suspension.z_s suspension.z_u --out $(OUT)/diagnose/record.csv
	target/release/harness diagnose scenarios/speed_bump.toml --measured $(OUT)/diagnose/record.csv --out $(OUT)/diagnose
	@cat $(OUT)/diagnose/report.md
	@echo "plots: $(OUT)/diagnose/measured_vs_simulated.png (before/after), $(OUT)/diagnose/residual_spectrum.png"

# The same scenarios stepped by the harness, by fmpy (Python master), by
# libcosim and by the in-process reference; prints the ratios and a sampled
# profile of the stepping loop per scenario (perf, when installed: share per
# FMU, for the master and for the results writer thread).
bench: fmus
	$(VPY) scripts/bench.py --scenario speed_bump road_30kmh seat_regenerative full_vehicle_stack --stop 1.0

# The measured-data loop timed: two 10 s records that together cover the whole
# vocabulary (road_30kmh with strut friction; seat_regenerative, cut to 10 s,
# with cogging torque), 2 % noise, diagnosed with --threads 2 and --threads 1.
# Prints the times, the simulations, one plain run's time, the verdicts.
bench-diagnose: fmus
	$(VPY) scripts/bench_diagnose.py --out $(OUT)/bench_diagnose

# One 64-variant sweep three ways: serial, local parallel (2 jobs), Dask
# (LocalCluster, 2 worker processes); wall times, ratios, overhead per task.
bench-sweep: fmus
	$(VPY) scripts/bench_sweep.py --out $(OUT)/bench_sweep

# The bundled design studies (docs/sweeps.md), each a harness sweep into
# out/studies/<name>/ (table.csv, table.parquet, plots/), then their findings:
# the beam's tip mass x load resistance beside the closed-form optimum; the
# stack's mount x road class x speed (two seeds); the seat controller's gains
# against SEAT and regenerated energy (Pareto front). A rerun resumes.
STUDY_OUT := $(OUT)/studies
studies: fmus
	target/release/harness sweep studies/beam_tip_mass_load.toml --quiet --out $(STUDY_OUT)/beam \
		--levels piezo_beam.m_tip=0,0.002,0.005,0.01 --vary power_electronics.r_load=1e4..1e6:13:log \
		--pareto "max:mean load power,min:peak voltage"
	target/release/harness sweep studies/stack_series.toml --quiet --out $(STUDY_OUT)/stack_series --stop 2 \
		--levels road.iso_class=2,3,4 --levels road.speed=5.5556,8.3333,13.8889 --seeds 2 \
		--pareto "max:mean harvested power,min:RMS body acceleration"
	target/release/harness sweep studies/stack_parallel.toml --quiet --out $(STUDY_OUT)/stack_parallel --stop 2 \
		--levels road.iso_class=2,3,4 --levels road.speed=5.5556,8.3333,13.8889 --seeds 2 \
		--pareto "max:mean harvested power,min:RMS body acceleration"
	target/release/harness sweep scenarios/seat_regenerative.toml --quiet --out $(STUDY_OUT)/seat --stop 20 \
		--set bldc_actuator.r_e=0.0045 --set controller.c_short=786.2 \
		--vary controller.k1=100..5000:log --vary controller.k2=0..4000 --samples 16 --seed 1 \
		--pareto "min:SEAT (Wd),max:energy regenerated"
	$(PYTHON) studies/summarise.py $(STUDY_OUT)

# Formatting, lints, then both suites; make fails when any fails (pytest's
# "no tests collected", exit 5, included). pytest runs on 2 workers, a test
# file per worker (module fixtures are computed once).
# The cases that take minutes each (whole diagnoses with calibration) are
# marked (Rust: #[ignore], pytest: @pytest.mark.long) and left to test-long.
test: fmus
	@status=0; \
	$(CARGO) fmt --all --check || { echo "make test: cargo fmt --check failed (run cargo fmt --all)"; status=1; }; \
	$(CARGO) clippy --workspace --all-targets --release -- -D warnings || { echo "make test: clippy failed"; status=1; }; \
	$(CARGO) test --workspace --release --no-fail-fast || { echo "make test: cargo test failed"; status=1; }; \
	FMU_DIST=$(abspath $(DIST)) $(VPY) -m pytest tests -q -m "not long" -n 2 --dist loadfile || { echo "make test: pytest failed (exit $$?)"; status=1; }; \
	exit $$status

# The parser fuzz and the leak check of `make test`, longer: 20,000 mutants
# per parser (1,000 in make test), 5,000 load cycles per unit (1,000).
fuzz-long: dist
	FUZZ_CASES=20000 FMU_DIST=$(abspath $(DIST)) $(CARGO) test --release -p harness --test fuzz
	LEAK_CYCLES=5000 FMU_DIST=$(abspath $(DIST)) $(CARGO) test --release -p harness --test leaks -- --nocapture

# The long cases only (about 25 minutes on 2 cores once built).
test-long: fmus
	@status=0; \
	FMU_DIST=$(abspath $(DIST)) $(CARGO) test --release -p harness --test diagnose -- --ignored || { echo "make test-long: cargo test failed"; status=1; }; \
	FMU_DIST=$(abspath $(DIST)) $(VPY) -m pytest tests -q -m long -n 2 --dist load || { echo "make test-long: pytest failed (exit $$?)"; status=1; }; \
	exit $$status

clean:
	rm -rf $(DIST) $(OUT) .pytest_cache tests/__pycache__ scripts/__pycache__
	$(CARGO) clean

distclean: clean
	rm -rf $(VENV) $(REPORT_ASSETS)/node_modules
