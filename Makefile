# gne — the two commands a new user needs: `make run` and `make test`.
PY      := .venv/bin/python
PIP     := .venv/bin/pip
TORCH   := torch==2.13.0
export MUJOCO_GL := disable

.PHONY: run test bench clean-store venv

venv: .venv/.installed

# torch first (pinned: a plain `torch` pulls a multi-GB CUDA build), then the package with
# its pinned-range dependencies, so nothing re-resolves torch.
.venv/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PIP) install -q --upgrade pip
	$(PIP) install -q $(TORCH)
	$(PIP) install -q -e '.[test]'
	touch $@

# A short Acrobot experiment (RSActor, a few minutes) into the default store ./mlflow.db
run: venv
	$(PY) -m gne.run env=acrobot budget.N=20 threads=2

test: venv
	$(PY) -m pytest

bench: venv
	$(PY) bench/bench_planning.py
	$(PY) bench/bench_model_fit.py

clean-store:
	rm -rf mlflow.db mlartifacts
