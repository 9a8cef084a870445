# phonenav: the front door. Everything below is a thin wrapper over CMakePresets.json.
#
#   make demo       the first thing to run: installs only what the demo needs (DEMO_PACKAGES), builds only the
#                   library and the CLI (preset `demo`, same directory as `release`), then
#                   `build/release/phonenav demo --out out/demo`
#   make test       deps + build, then ctest on build/release, then the Python tests (reuses the demo's objects)
#   make deps       install the Debian packages of every target (DEB_PACKAGES), only the missing ones
#                   (apt-get update only when something is missing; sudo when not root); `make deps-demo`: the
#                   demo's only
#   make build      configure + build the release preset (library, CLI, tests, benchmarks, Python module)
#   make bench      deps + build, run build/release/bench/phonenav_bench; JSON in out/bench/bench.json
#   make sanitize   deps, then configure/build/ctest the `sanitize` preset (ASan + UBSan, build/sanitize), the
#                   "unit" label; SANITIZE_TESTS=sanitize-full runs the whole suite (unit and slow labels) with
#                   the slow tests at PHONENAV_TEST_SCALE=0.2 (tests/test_util.hpp: fewer seeds and shorter
#                   drives, every code path), as CI does
#   make fuzz       deps, then fuzz/run.sh: build the libFuzzer targets (clang, preset `fuzz`, build/fuzz) and run
#                   each FUZZ_SECONDS (default 5) from fuzz/corpus/
#   make paper      the paper's studies and figures -> docs/results.md, docs/results_real.md (below)
#   make clean      remove build/ and out/ (everything the targets above create)
#
# Variables:
#   WERROR=1   treat warnings as errors. The release build then uses the `ci` configure preset (same
#              directory build/release, PHONENAV_WERROR=ON); `make sanitize WERROR=1` and `make demo WERROR=1`
#              pass -DPHONENAV_WERROR=ON. Default 0. CI (.ci/run) runs `make test WERROR=1`, then
#              `make sanitize SANITIZE_TESTS=sanitize-full` and `make fuzz`.
#   JOBS=N     parallel build jobs (default: nproc).
#   PYTHON     interpreter for the Python tests (default /usr/bin/python3).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := build

WERROR ?= 0
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PYTHON ?= /usr/bin/python3
SANITIZE_TESTS ?= sanitize
FUZZ_SECONDS ?= 5

ifneq ($(filter 1 ON On on YES yes TRUE true,$(WERROR)),)
  PRESET := ci
  WERROR_CMAKE := ON
else
  PRESET := release
  WERROR_CMAKE := OFF
endif

BUILD_DIR := build/release
CLI := $(BUILD_DIR)/phonenav
BENCH := $(BUILD_DIR)/bench/phonenav_bench

# What the library and the CLI need (make demo): a compiler, CMake and the libraries they build against.
DEMO_PACKAGES := build-essential cmake pkg-config libeigen3-dev libgeographiclib-dev libcli11-dev \
  libyaml-cpp-dev nlohmann-json3-dev libfast-float-dev libzip-dev
# The rest: tests, benchmarks, the Python package and its tests, the plots, Dask, the sanitizer and fuzz builds.
TEST_PACKAGES := libgtest-dev libgmock-dev libbenchmark-dev \
  python3-numpy python3-matplotlib python3-pytest python3-pybind11 pybind11-dev python3-pandas \
  python3-dask python3-distributed clang libclang-rt-14-dev
# Every package (CI installs only these).
DEB_PACKAGES := $(DEMO_PACKAGES) $(TEST_PACKAGES)

.PHONY: deps deps-demo build demo test bench sanitize fuzz clean

deps: PACKAGES := $(DEB_PACKAGES)
deps-demo: PACKAGES := $(DEMO_PACKAGES)
deps deps-demo:
	@missing=""; \
	for p in $(PACKAGES); do \
	  status="$$(dpkg -s "$$p" 2>/dev/null || true)"; \
	  case "$$status" in *"Status: install ok installed"*) ;; *) missing="$$missing $$p" ;; esac; \
	done; \
	if [ -z "$$missing" ]; then echo "$@: all $(words $(PACKAGES)) packages installed"; exit 0; fi; \
	echo "$@: installing:$$missing"; \
	if [ "$$(id -u)" -eq 0 ]; then sudo=""; \
	elif command -v sudo >/dev/null 2>&1; then sudo="sudo"; \
	else echo "$@: not root and no sudo; install as root:$$missing" >&2; exit 1; fi; \
	$$sudo apt-get update; \
	$$sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $$missing

build: deps
	cmake --preset $(PRESET)
	cmake --build --preset $(PRESET) -j $(JOBS)
	@echo "CLI: $(CLI)"

# Only the library and the CLI, in build/release with the release flags: `make test` afterwards compiles the
# tests, benchmarks and bindings and reuses every object built here.
demo: deps-demo
	cmake --preset demo -DPHONENAV_WERROR=$(WERROR_CMAKE)
	cmake --build --preset demo -j $(JOBS)
	$(CLI) demo --out out/demo

test: build
	ctest --test-dir $(BUILD_DIR) --output-on-failure -j2
	@# ---- Python tests: the lead adds the pytest step here ------------------------------------------
	PYTHONPATH=$(BUILD_DIR)/python $(PYTHON) -m pytest -q python/tests
	@# ------------------------------------------------------------------------------------------------

bench: build
	mkdir -p out/bench
	$(BENCH) --benchmark_out=out/bench/bench.json --benchmark_out_format=json
	@echo "JSON: out/bench/bench.json"

sanitize: deps
	cmake --preset sanitize -DPHONENAV_WERROR=$(WERROR_CMAKE)
	cmake --build --preset sanitize -j $(JOBS)
	ctest --preset $(SANITIZE_TESTS)

fuzz: deps
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_BUILD_JOBS=$(JOBS) fuzz/run.sh

clean:
	rm -rf build out

# ---- the paper's studies ---------------------------------------------------------------------------
#   make paper   run every study (Monte Carlo on the paper's trajectory and on the saved realizations, simulated
#                drives, GNSS outages, the real-drive field study -> docs/results_real.md), then `make plots` and
#                tools/make_results.py -> docs/results.md
#   make plots   regenerate the figures in docs/figures/ from the study outputs in out/paper/ (PNG; SVG=1 for SVG)
PAPER_OUT := out/paper
PAPER_DATA := ../shared/data/paper-sim
PAPER_CFG := configs/paper-sim.yaml
PAPER_FIGS := docs/figures
REAL_DRIVE := ../shared/data/rtklibexplorer_drive0708
FIELD_DATA := ../shared/data
PAPER_RUNS ?= 100
SIM_RUNS ?= 20
PLOT_FLAGS := $(if $(filter 1,$(SVG)),--svg,)

.PHONY: paper plots

paper: build
	@mkdir -p $(PAPER_OUT)/trip $(PAPER_FIGS)
	@lscpu > $(PAPER_OUT)/machine.txt 2>/dev/null || true
	@cat /proc/loadavg > $(PAPER_OUT)/loadavg.txt 2>/dev/null || true
	@date +%s.%N > $(PAPER_OUT)/.start
	$(CLI) montecarlo --paper $(PAPER_DATA)/trajectory --runs $(PAPER_RUNS) --seed 1 --config $(PAPER_CFG) -o $(PAPER_OUT)/mc_paper
	$(CLI) montecarlo --paper $(PAPER_DATA)/trajectory --runs $(PAPER_RUNS) --seed 1 --config $(PAPER_CFG) --smooth -o $(PAPER_OUT)/mc_paper_smooth
	$(CLI) montecarlo --realizations $(PAPER_DATA) --config $(PAPER_CFG) -o $(PAPER_OUT)/mc_saved
	$(CLI) montecarlo --scenario scenarios/default.yaml --runs $(SIM_RUNS) --seed 1 -o $(PAPER_OUT)/mc_sim
	$(CLI) montecarlo --scenario scenarios/realistic.yaml --runs 50 --seed 1 --settle 120 -o $(PAPER_OUT)/mc_realistic
	$(CLI) montecarlo --scenario scenarios/lever_arm.yaml --runs 50 --seed 1 --settle 120 --config configs/lever-arm.yaml -o $(PAPER_OUT)/mc_lever
	$(CLI) montecarlo --scenario scenarios/realistic.yaml --runs 50 --seed 1 --settle 120 --config configs/lever-arm.yaml -o $(PAPER_OUT)/mc_realistic_lever
	$(CLI) outage --paper $(PAPER_DATA) --config $(PAPER_CFG) -o $(PAPER_OUT)/outage_paper
	$(CLI) outage --paper $(PAPER_DATA) --generate $(PAPER_RUNS) --seed 1 --config $(PAPER_CFG) -o $(PAPER_OUT)/outage_paper_mc
	$(CLI) outage --scenario scenarios/default.yaml --runs $(SIM_RUNS) --seed 1 -o $(PAPER_OUT)/outage_sim
	if [ -d $(REAL_DRIVE) ]; then $(CLI) outage --format rtklibexplorer --imu $(REAL_DRIVE) --truth $(REAL_DRIVE) \
	  --truth-format rtklibexplorer -o $(PAPER_OUT)/outage_real; fi
	$(CLI) run --imu $(PAPER_DATA)/run_001/imu.csv --gnss $(PAPER_DATA)/run_001/gnss.csv --config $(PAPER_CFG) \
	  -o $(PAPER_OUT)/trip/nav.csv --summary $(PAPER_OUT)/trip/summary.json -q
	@echo "$(CLI) run --imu $(PAPER_DATA)/run_001/imu.csv --gnss $(PAPER_DATA)/run_001/gnss.csv --config $(PAPER_CFG) -o $(PAPER_OUT)/trip/nav.csv --summary $(PAPER_OUT)/trip/summary.json -q" > $(PAPER_OUT)/commands.txt
	if [ -d $(FIELD_DATA)/rtklibexplorer_drive0708 ] || [ -d $(FIELD_DATA)/comma2k19_example1 ]; then \
	  $(CLI) fieldstudy --data $(FIELD_DATA) -o $(PAPER_OUT)/field --markdown docs/results_real.md; fi
	$(MAKE) --no-print-directory -o build plots
	@echo "$$(date +%s.%N) $$(cat $(PAPER_OUT)/.start)" | awk '{printf "%.1f\n", $$1 - $$2}' > $(PAPER_OUT)/make_paper_time.txt
	$(PYTHON) tools/make_results.py --in $(PAPER_OUT) --out docs/results.md --figures $(PAPER_FIGS)

plots: build
	@mkdir -p $(PAPER_FIGS)
	$(CLI) plot trajectory --truth $(PAPER_DATA)/trajectory/truth.csv --gnss $(PAPER_DATA)/run_001/gnss.csv \
	  --title "The paper's simulated trajectory (Fig. 2)" -o $(PAPER_FIGS)/fig2_trajectory.png $(PLOT_FLAGS)
	$(CLI) plot speed --truth $(PAPER_DATA)/trajectory/truth.csv --gnss $(PAPER_DATA)/run_001/gnss.csv \
	  --title "Horizontal speed (Fig. 3)" -o $(PAPER_FIGS)/fig3_speed.png $(PLOT_FLAGS)
	$(CLI) plot montecarlo --curves $(PAPER_OUT)/mc_paper/curves.csv --results $(PAPER_OUT)/mc_paper/results.json \
	  --mount -o $(PAPER_FIGS)/fig4_montecarlo.png $(PLOT_FLAGS)
	$(CLI) plot montecarlo --curves $(PAPER_OUT)/mc_saved/curves.csv --reference $(PAPER_OUT)/mc_saved/curves_reference.csv \
	  --results $(PAPER_OUT)/mc_saved/results.json --mount \
	  --title "The 20 saved realizations: ours and the authors' filter" -o $(PAPER_FIGS)/fig4_saved_vs_authors.png $(PLOT_FLAGS)
	$(CLI) plot montecarlo --curves $(PAPER_OUT)/mc_sim/curves.csv --results $(PAPER_OUT)/mc_sim/results.json \
	  --mount --title "Simulated drives (scenarios/default.yaml)" -o $(PAPER_FIGS)/fig4_sim.png $(PLOT_FLAGS)
	$(CLI) plot outage --curves $(PAPER_OUT)/outage_paper/curves.csv --label "realizations 1-20" \
	  --curves $(PAPER_OUT)/outage_paper_mc/curves.csv --label "100 fresh realizations" --authors \
	  --title "GNSS outage 68 s to the end of the paper's data (Fig. 5)" -o $(PAPER_FIGS)/fig5_outage_paper.png $(PLOT_FLAGS)
	$(CLI) plot outage --curves $(PAPER_OUT)/outage_sim/curves.csv \
	  --title "60 s GNSS outages from 240 s, simulated drives (Fig. 5 protocol)" -o $(PAPER_FIGS)/fig5_outage_sim.png $(PLOT_FLAGS)
	if [ -f $(PAPER_OUT)/outage_real/curves.csv ]; then $(CLI) plot outage --curves $(PAPER_OUT)/outage_real/curves.csv \
	  --title "60 s GNSS outages from 240 s, a real drive (rtklibexplorer drive_0708, RTK reference)" \
	  -o $(PAPER_FIGS)/fig5_outage_real.png $(PLOT_FLAGS); fi
	$(CLI) plot mount --nav $(PAPER_OUT)/trip/nav.csv --meta $(PAPER_DATA)/run_001/meta.json \
	  --title "Realization 1: mount estimate and yaw hypotheses" -o $(PAPER_FIGS)/trip_mount.png $(PLOT_FLAGS)
