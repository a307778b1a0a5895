# Entry points; each creates .venv on first use.
#   make compare   the side-by-side comparison of the controllers (the main job)
#   make test      the test suite
#   make train     behaviour cloning + PPO -> agents/models/ppo_lane_following.zip (ARGS: python -m train ppo options)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
export SDL_VIDEODRIVER ?= offscreen
export MPLBACKEND ?= Agg

.PHONY: compare test bench train setup clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first and pinned: 2.13.0 is a CPU build on the project machines.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test,control]'
	touch $@

setup: $(VENV)/.installed

compare: setup
	$(PY) -m eval compare $(ARGS)

bench: setup
	$(PY) -m eval bench all $(ARGS)

test: setup
	$(PY) -m pytest $(ARGS)

train: setup
	$(PY) -m train ppo --out agents/models/ppo_lane_following.zip $(ARGS)

clean:
	rm -rf $(VENV) results
