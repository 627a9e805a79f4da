# Two commands do all the set-up on a fresh machine: `make reproduce` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
OUT    ?= results

.PHONY: reproduce test bench lint clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $@

# the reproduction's report embeds two motion clips (MP4): imageio-ffmpeg, the `animation` extra
$(VENV)/.installed-reproduce: $(VENV)/.installed pyproject.toml
	$(PY) -m pip install --quiet -e '.[animation]'
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed pyproject.toml
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

reproduce: $(VENV)/.installed-reproduce
	$(VENV)/bin/spacerobot reproduce --out $(OUT)

test: $(VENV)/.installed-test
	$(PY) -m ruff check src tests benchmarks
	$(PY) -m pytest -n 2 --dist loadfile

bench: $(VENV)/.installed-test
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
