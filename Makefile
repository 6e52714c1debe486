# Two commands set everything up on a fresh machine: `make train` and `make test`.
# Interpreter: CPython 3.11 (the machine default here; jax 0.10.2 is the newest wheel for it).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test test-all lint train demo bench reproduce peer-venv clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,bench,interop]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist worksteal -m "not slow" tests

test-all: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist worksteal tests

# ruff's rules and line length are in pyproject.toml ([tool.ruff]); the tree is kept in ruff's format (CI runs both).
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

demo: $(STAMP)
	$(PY) -m jaxmarl_pe.demo

# The paper's protocol on cooperative communication (25,000 episodes) under the default preset, issue 30's general
# preset `tuned_matd3_bound` (conf/train.yaml); openai's released recipe is one override away: add `algo=maddpg`.
train: $(STAMP)
	$(PY) -m jaxmarl_pe.train scenario=simple_speaker_listener

bench: $(STAMP)
	$(PY) -m benchmarks.run

# The paper's tables: Table 1's four rows, then Tables 2-5 and Fig. 3 (left) with the faithful and the preset
# rows and the accel5 lever's, then Table 3's diagnosis (what the trained predator-prey teams do), then the two
# extensions (inferred policies; ensembles, Table 6 and Fig. 3 right). Days on 2 cores (the README gives the
# logged times); the studies skip what is finished, and the appendix and ensembles studies resume a stopped run.
# Every run names its preset (the faithful rows `algo=maddpg`, openai's recipe), not the default preset of `train`.
reproduce: $(STAMP)
	bash experiments/table1_speaker_listener.sh
	$(PY) -m experiments.table1_baselines all
	$(PY) -m experiments.appendix_study all --preset both --workers 2
	$(PY) -m experiments.appendix_study all --preset accel5 --workers 2
	$(PY) -m experiments.table3_diagnose
	$(PY) -m experiments.infer_policies all
	$(PY) -m experiments.ensembles all

# Optional: BenchMARL (PyTorch) MADDPG, measured beside ours by `make bench` when present.
peer-venv:
	test -x .venv-peer/bin/python || $(PYTHON) -m venv .venv-peer
	echo '*' > .venv-peer/.gitignore
	.venv-peer/bin/python -m pip install -q --upgrade pip
	.venv-peer/bin/python -m pip install -q torch==2.13.0
	.venv-peer/bin/python -m pip install -q torch==2.13.0 benchmarl==1.5.2 vmas==1.5.2 torchrl==0.11.1 \
		tensordict==0.11.0 torchvision==0.28.0 av==13.1.0

# Optional: AgileRL (PyTorch) MADDPG on mpe2 simple_speaker_listener_v4 (benchmarks/peer_agilerl.py).
# Its own venv: agilerl 2.58.0 pins tensordict==0.13.0, while benchmarl 1.5.2's torchrl 0.11.1 needs
# tensordict 0.11, so the two cannot share .venv-peer. Same CPU torch as .venv-peer, installed first, alone.
# peft/transformers: agilerl 2.58.0 imports peft at `import agilerl.algorithms` but declares it only in
# its [llm] extras; these are the versions those extras pin.
.PHONY: peer-venv-agilerl
peer-venv-agilerl:
	test -x .venv-agilerl/bin/python || $(PYTHON) -m venv .venv-agilerl
	echo '*' > .venv-agilerl/.gitignore
	.venv-agilerl/bin/python -m pip install -q --upgrade pip
	.venv-agilerl/bin/python -m pip install -q torch==2.13.0
	.venv-agilerl/bin/python -m pip install -q torch==2.13.0 agilerl==2.58.0 mpe2==1.1.1 \
		peft==0.21.0 transformers==5.14.1

clean:
	rm -rf $(VENV) .pytest_cache
