# Two commands: `make demo` (the main job) and `make test` (the whole suite).
# Both create .venv from the pinned requirements.txt when it is missing, and reuse it after.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# ROS traffic never leaves this machine; each shell may pick its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42

.PHONY: demo test test-slow bench venv clean

venv: $(STAMP)

$(STAMP): requirements.txt src/force_control/setup.py src/sim_stage/setup.py
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps \
		--no-build-isolation --use-pep517 -e src/sim_stage -e src/force_control
	@touch $(STAMP)

# The three nodes as real processes in real time, TTCA on the paper's sine test for 15 s,
# recorded into bags/, then analysed and plotted.
demo: $(STAMP)
	$(BIN)/force_experiment demo

test: $(STAMP)
	$(BIN)/python -m pytest

# The opt-in long tests (the hour-long soak, src/sim_stage/test/test_soak.py; SOAK_S=60 tries it in a minute),
# with their progress lines.
test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow -s

bench: $(STAMP)
	$(BIN)/python bench/offline_sweep.py
	$(BIN)/python bench/bag_decode.py --minutes 1
	$(BIN)/python bench/lockstep_throughput.py
	$(BIN)/python bench/realtime_loop.py --duration 60
	$(BIN)/python bench/recorder_throughput.py

clean:
	rm -rf $(VENV) ros2_ws/build ros2_ws/install ros2_ws/log
