# swarmtrack: the two commands are `make run` and `make test`.
#
# Every target first makes sure the system prerequisites are there (a C
# compiler; CMake, OpenBLAS/LAPACK and gfortran's runtime for the solver
# back-ends): missing Debian packages are installed with apt-get when this
# user may, otherwise the exact command to run is printed.

CARGO ?= cargo
# Debian packages the build links against or invokes: a C/C++ compiler;
# CMake for OSQP's C sources (osqp-sys); OpenBLAS/LAPACK for Clarabel's PSD
# cones (feature `sdp`), which links gfortran's runtime.
APT_PACKAGES := gcc g++ make cmake pkg-config libopenblas-dev gfortran
# Proof that each is present (dpkg on Debian; the tools themselves elsewhere).
PREREQ_CHECK := command -v cc >/dev/null && command -v c++ >/dev/null && command -v cmake >/dev/null && \
  command -v gfortran >/dev/null && command -v pkg-config >/dev/null && \
  { ! command -v dpkg-query >/dev/null || dpkg-query -W -f='$${Status}' libopenblas-dev 2>/dev/null | grep -q 'install ok installed'; }

# The browser test of the replay page (tests/replay_browser.rs) drives
# Debian's Chromium through ChromeDriver, and the fleet over failing links
# (tests/fleet_netns.rs) makes network namespaces with iproute2's `ip`;
# only `make test` needs them.
BROWSER_PACKAGES := chromium chromium-driver iproute2
BROWSER_CHECK := command -v chromium >/dev/null && command -v chromedriver >/dev/null && command -v ip >/dev/null

# $(call ensure,CHECK,PACKAGES): installs PACKAGES with apt-get unless CHECK
# passes (as root, or through sudo), else prints the command to run.
define ensure
	@if ! ( $(1) ); then \
	  echo "swarmtrack: installing missing system packages: $(2)"; \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $(2) || \
	      { apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $(2); }; \
	  elif command -v sudo >/dev/null && command -v apt-get >/dev/null; then \
	    sudo DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $(2); \
	  else \
	    echo "swarmtrack: cannot install packages here; run: sudo apt-get install -y $(2)"; exit 1; \
	  fi; \
	  ( $(1) ) || { echo "swarmtrack: prerequisites still missing; run: sudo apt-get install -y $(2)"; exit 1; }; \
	fi
endef

.PHONY: all prereq prereq-browser build run test bench lint doc clean python python-test

all: build

prereq:
	$(call ensure,$(PREREQ_CHECK),$(APT_PACKAGES))
	@command -v $(CARGO) >/dev/null || { echo "swarmtrack: cargo not found; install Rust with rustup (https://rustup.rs)"; exit 1; }

prereq-browser:
	$(call ensure,$(BROWSER_CHECK),$(BROWSER_PACKAGES))

build: prereq
	$(CARGO) build --release

# The default scenario (Table 9.1, slow targets, quadrotors, synchronous):
# writes out/table-9-1-slow-quadrotor-sync/{summary.json,trace.jsonl,cost,paths}.{svg,png}
run: prereq
	$(CARGO) run --release --quiet -- run

test: prereq prereq-browser
	$(CARGO) fmt --all -- --check
	$(CARGO) fmt --manifest-path examples/out_of_tree/Cargo.toml -- --check
	$(CARGO) test --workspace
	# the example runs too (built by the tests)
	$(CARGO) run --quiet --example run_scenario >/dev/null
	# a user's crate outside the workspace (examples/out_of_tree): its own
	# assignment, formulation, back-end, vehicle and controller in the
	# closed loop through the public API; it shares target/ with the
	# workspace, so only its own crate and the facade are built again
	CARGO_TARGET_DIR=$(CURDIR)/target $(CARGO) test --manifest-path examples/out_of_tree/Cargo.toml
	# the Python package, installed the documented way, and its tests (they
	# compare against the `swarmtrack` command `cargo test` just built)
	$(MAKE) --no-print-directory python-test SWARMTRACK_BIN=$(CURDIR)/target/debug/swarmtrack
	# feature combinations other than the default: the facade without any
	# optional part, and the solvers crate with each back-end alone
	$(CARGO) build --quiet --no-default-features
	$(CARGO) build --quiet -p swarmtrack-solvers --no-default-features
	for f in clarabel osqp sdp; do \
	  $(CARGO) build --quiet -p swarmtrack-solvers --no-default-features --features $$f || exit 1; \
	done

# The Python package (python/): a virtual environment in .venv with the
# test tools, and the package built from source and installed into it by
# the documented command, `pip install ./python` (maturin builds the
# extension module in release into this workspace's target/).
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
PY_TOOLS := maturin numpy gymnasium pettingzoo pytest mypy

python: prereq
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check $(PY_TOOLS)
	$(PY) -m pip install --quiet --disable-pip-version-check ./python

# pytest (PettingZoo's and Gymnasium's own checks among them) and mypy
# --strict on the example, against the installed package. The tests compare
# with the `swarmtrack` command: SWARMTRACK_BIN when set, else `cargo run`.
python-test: python
	SWARMTRACK_BIN=$(SWARMTRACK_BIN) $(VENV)/bin/pytest -q python/tests
	cd python && $(VENV)/bin/mypy --strict examples/table_9_1.py examples/bench_env.py swarmtrack

bench: prereq
	$(CARGO) bench --workspace

lint: prereq
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	CARGO_TARGET_DIR=$(CURDIR)/target $(CARGO) clippy --manifest-path examples/out_of_tree/Cargo.toml --all-targets -- -D warnings

doc: prereq
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps

clean:
	$(CARGO) clean
	rm -rf out
