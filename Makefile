# Two commands do all the set-up on a fresh machine: `make reproduce` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= results

.PHONY: reproduce test bench lint clean

# Installs go through uv (https://docs.astral.sh/uv/), which the venv's own pip puts into the venv (an existing
# venv gets it too): uv downloads and installs the ~65 packages in parallel, where pip takes them one after
# another. A fresh clone's `make .venv/.installed-test` with empty caches took 27-29 s, against pip's 83-86 s
# (2 cores, 2026-12-21, ABBA), and installed the same versions. --compile-bytecode writes the .pyc files at
# install, as pip does (without them every import compiles from source where PYTHONDONTWRITEBYTECODE is set).
# If uv cannot be installed or its install fails, pip does the same install.
define install
	@echo "installing $(1) into $(VENV)"
	@$(PY) -m uv --version >/dev/null 2>&1 || $(PY) -m pip install --quiet 'uv>=0.5' >/dev/null 2>&1 || true
	@if $(PY) -m uv --version >/dev/null 2>&1 && $(PY) -m uv pip install --quiet --python $(PY) --compile-bytecode $(1); \
	then :; else echo "make: installing with pip instead of uv" >&2; \
	$(PY) -m pip install --quiet --upgrade pip && $(PY) -m pip install --quiet $(1); fi
endef

# The editable install's own source tree gets no bytecode from the install, and where PYTHONDONTWRITEBYTECODE is
# set (this machine kind, and so CI) Python never writes it: every process then compiled the package's modules
# from source: in a fresh clone `import spacerobot` took 0.49-0.61 s without them and 0.39-0.41 s with them (6
# fresh processes each, in the order without, with, without; 2026-12-21). Every test subprocess, campaign worker
# and cold start pays that. compileall writes the .pyc files explicitly before each job and skips those that are
# up to date (0.06 s then). It never stops a job: a file it cannot write is compiled at import, as before.
BYTECODE = $(PY) -m compileall -q src >/dev/null 2>&1

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(call install,-e .)
	touch $@

# the reproduction's report embeds two motion clips (MP4): imageio-ffmpeg, the `animation` extra
$(VENV)/.installed-reproduce: $(VENV)/.installed pyproject.toml
	$(call install,-e '.[animation]')
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed pyproject.toml
	$(call install,-e '.[test]')
	touch $@

reproduce: $(VENV)/.installed-reproduce
	@$(BYTECODE) || true
	$(VENV)/bin/spacerobot reproduce --out $(OUT)

test: $(VENV)/.installed-test
	@$(BYTECODE) || true
	$(PY) -m ruff check src tests benchmarks
	$(PY) -m pytest -n 2 --dist loadfile

bench: $(VENV)/.installed-test
	@$(BYTECODE) || true
	$(PY) benchmarks/bench_simulator.py
	$(PY) benchmarks/bench_controllers.py
	$(PY) benchmarks/bench_animation.py
	$(PY) benchmarks/bench_coldstart.py
	$(PY) benchmarks/bench_campaigns.py
	$(PY) benchmarks/bench_tuning.py

lint: $(VENV)/.installed-test
	$(PY) -m ruff check src tests benchmarks

clean:
	rm -rf $(VENV) $(OUT) build src/*.egg-info
