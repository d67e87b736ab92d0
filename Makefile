# vuf-force: the two commands a newcomer needs are `make demo` and `make test`.
# Both create .venv on a fresh machine, install the pinned dependencies and our five
# packages, set AMENT_PREFIX_PATH, and run.

PYTHON ?= python3
VENV ?= .venv
VENV_ABS := $(abspath $(VENV))
BIN := $(VENV_ABS)/bin
PKGS := vuf_msgs_py vuf_description vuf_arm_sim vuf_controller vuf_bringup
STAMP := $(VENV)/.vuf-installed
PKG_FILES := $(foreach p,$(PKGS),ros_ws/src/$(p)/setup.py ros_ws/src/$(p)/package.xml)

export AMENT_PREFIX_PATH := $(VENV_ABS)
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export MPLBACKEND := Agg
OUT ?= out/demo

.PHONY: setup demo test bench paper clean-venv

setup: $(STAMP)

$(STAMP): requirements.lock $(PKG_FILES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade 'pip>=24'
	$(BIN)/python -m pip install --quiet -r requirements.lock
	# compat mode puts each package on sys.path, so a tests/<pkg> folder never shadows it
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation --config-settings editable_mode=compat $(foreach p,$(PKGS),-e ros_ws/src/$(p))
	$(BIN)/python -c "import rclpy, pinocchio, skfuzzy, rosbags, mcap_ros2; print('environment ready:', '$(VENV_ABS)')"
	# numba compiles the per-step kernels once, here, into vuf_msgs_py/numba-cache/<digest of the kernel sources>
	$(BIN)/python -m vuf_bringup.precompile
	touch $@

demo: $(STAMP)
	$(BIN)/vuf compare incline --strategies constant,ftsmc,vuf_mraic --backend ros --composed --out $(OUT) --overwrite

# Two workers: most of the suite waits (node start-up and discovery, lockstep hops, real-time
# runs) rather than computes. Whole files per worker (loadfile): module fixtures run once, and
# a test that starts nodes locks a ROS domain of its own (tests/conftest.py), so workers never meet.
TEST_WORKERS ?= 2
# numpy's and scipy's OpenBLAS start a thread per core: on 3x3..6x6 matrices beside a loaded
# second core its threads spin against each other (tests/vuf_bringup/test_ideal_contact.py:
# 50 s with 2 threads, 21 s with 1, at load 4.8)
test: export OPENBLAS_NUM_THREADS ?= 1

# --durations: the 25 slowest tests close the output, where the suite's time goes (docs/benchmarks.md)
test: $(STAMP)
	# a kernel edited since the set-up compiles here, once, not inside a timed test
	$(BIN)/python -m vuf_bringup.precompile
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=25

bench: $(STAMP)
	for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean-venv:
	rm -rf $(VENV)
