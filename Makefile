# Entry points; each creates .venv on first use.
#   make compare   the side-by-side comparison of the controllers (the main job; results/compare/)
#   make sweep     max and RMS lateral error against the delay, 0-0.3 s, every controller
#                  (results/sweep-delay/; the figure copied to docs/figures/delay_sweep.png)
#   make test      the test suite
#   make train     every shipped model: demos, then bc, ppo, bc-ppo, residual-ppo for seeds 0-2 -> agents/models/
#                  (hours on 2 cores; SEEDS="0 1 2" to choose)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
export SDL_VIDEODRIVER ?= offscreen
export MPLBACKEND ?= Agg

.PHONY: compare sweep test bench train setup clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first and pinned: 2.13.0 is a CPU build on the project machines.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test,control,ray]'
	touch $@

setup: $(VENV)/.installed

compare: setup
	$(PY) -m eval compare $(ARGS)

# Under 2 minutes of compute (56 runs: every controller, the learned ones with their seed-0 model);
# rerunning reuses the finished runs.
SWEEP_OUT ?= results/sweep-delay
sweep: setup
	$(PY) -m eval sweep --grid comm_delay_s=0:0.3:0.05 \
		--controllers clothoid pure-pursuit stanley mpc ppo bc bc-ppo residual-ppo \
		--track double-lane-change --speeds 20 --seeds 1 --out $(SWEEP_OUT) $(ARGS)
	mkdir -p docs/figures
	cp $(SWEEP_OUT)/report/figures/comm_delay_s__double-lane-change_20kph.png docs/figures/delay_sweep.png

bench: setup
	$(PY) -m eval bench all $(ARGS)

test: setup
	$(PY) -m pytest $(ARGS)

SEEDS ?= 0 1 2
train: setup
	$(PY) -m train demos --out results/minari
	for s in $(SEEDS); do $(PY) -m train bc --seed $$s --demos results/minari --tensorboard-log results/tb || exit 1; done
	for a in ppo bc-ppo residual-ppo; do for s in $(SEEDS); do \
	  $(PY) -m train $$a --seed $$s --tensorboard-log results/tb --checkpoint-dir results/checkpoints \
	    $$([ $$a = residual-ppo ] && echo --subproc) || exit 1; done; done
	$(PY) -m train curves --out docs/figures

clean:
	rm -rf $(VENV) results
