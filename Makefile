# fpr workspace targets. Everything runs through scripts/env.sh (venv + ROS prefix +
# install/setup.bash + ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST + RMW_IMPLEMENTATION).
#
#   make setup   venv, pinned requirements (only if changed), CMake fix, colcon build
#   make build   colcon build only (skips the pip check; a missing venv is still set up)
#   make lint    setup, then ruff (ruff.toml: pycodestyle, pyflakes, 120 characters) and mypy (mypy.ini)
#   make test    setup (fast when nothing changed), lint, then pytest over every <pkg>/test/
#                e.g. make test PYTEST_ARGS='-m "not slow"'   or   PYTEST_ARGS='-k roundtrip'
#   make test-bounds  setup, then the ROS-free tests again on kernels compiled with numba's bounds
#                checks (NUMBA_BOUNDSCHECK=1, own cache under build/): an out-of-range index in a
#                kernel raises IndexError instead of reading or writing past an array
#   make demo    setup, then the fpr-demo console script of fpr_bringup (DEMO_ARGS=...)
#   make bench   setup, then every benchmarks/*.py
#   make clean   remove build/ install/ log/ and the compiled extensions (make distclean also .venv/)

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
ENV := cd $(ROOT) && FPR_ENV_QUIET=1 source scripts/env.sh &&
PYTEST_ARGS ?=
DEMO_ARGS ?=
TEST_DIRS = $(sort $(wildcard $(ROOT)/*/test))

.PHONY: setup build lint test test-bounds demo bench clean distclean

setup:
	bash $(ROOT)/scripts/setup.sh

build:
	bash $(ROOT)/scripts/setup.sh --build-only

lint: setup
	$(ENV) ruff check . && mypy

test: setup lint
	$(ENV) FPR_REQUIRE_ROS=1 python -m pytest $(TEST_DIRS) $(PYTEST_ARGS)

test-bounds: setup
	$(ENV) NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR=$(ROOT)/build/numba-boundscheck \
	  python -m pytest $(TEST_DIRS) -p no:cacheprovider $(PYTEST_ARGS) -m "not ros"  # last -m wins: never ROS

demo: setup
	$(ENV) "$(ROOT)/install/fpr_bringup/lib/fpr_bringup/fpr-demo" $(DEMO_ARGS)

bench: setup
	@$(ENV) shopt -s nullglob; files=(benchmarks/*.py); \
	if [ $${#files[@]} -eq 0 ]; then echo "no benchmarks/*.py"; exit 0; fi; \
	rc=0; for f in "$${files[@]}"; do echo "=== $$f"; python "$$f" || { echo "FAILED: $$f"; rc=1; }; done; exit $$rc

clean:
	rm -rf $(ROOT)/build $(ROOT)/install $(ROOT)/log $(ROOT)/.pytest_cache
	find $(ROOT) -path $(ROOT)/.venv -prune -o -path $(ROOT)/.git -prune -o \
	  \( -name __pycache__ -o -name '*.egg-info' \) -type d -print0 | xargs -0 rm -rf
	rm -f $(ROOT)/fpr_control/fpr_control/maths/_pinocchio_bridge*.so $(ROOT)/fpr_sim/fpr_sim/plant/_plant_step*.so  # the C++
	# extensions (the controller's bridge, the plant's step), built in place by --symlink-install

distclean: clean
	rm -rf $(ROOT)/.venv $(ROOT)/.fpr-setup.lock
