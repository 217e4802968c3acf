# gne — the two commands a new user needs: `make run` and `make test`.
PY      := .venv/bin/python
PIP     := .venv/bin/pip
TORCH   := torch==2.13.0
export MUJOCO_GL := disable

.PHONY: run test test-slow ci lint bench clean-store venv

venv: .venv/.installed

# torch first (pinned: a plain `torch` pulls a multi-GB CUDA build), then the package with
# its pinned-range dependencies and the test + lint tools, so nothing re-resolves torch.
.venv/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PIP) install -q $(TORCH)
	$(PIP) install -q -e '.[test,lint,cluster,sbx]'
	touch $@

# A short Acrobot experiment (RSActor, 20 episodes) into the default store ./mlflow.db, on
# Acrobot's defaults: the fit preset acrobot_fast (its first 11 fits are the paper's, the
# later ones capped: ≈ 35 s against ≈ 50 s with the full fit, docs/benchmarks.md) and the
# compiled rollout (planner=rs_compiled; its first decision compiles it). One torch thread: two on a 2-core
# machine run ~10x slower as soon as anything else runs. On an idle machine with many cores
# more threads help: make run THREADS=8
run: venv
	$(PY) -m gne.run env=acrobot budget.N=20 threads=$(or $(THREADS),1)

# the suite without the long end-to-end tests (every brick's contract and the real MLflow
# store are in it: a few minutes on 2 cores); test-slow: the rest (real servers, sweeps of
# many jobs, killed processes); ci: all of it from a fresh clone (.ci/run). Both on every
# core: a pytest-xdist worker per core, each test at one torch thread, the tests that cannot
# share the machine in groups run one after another (tests/helpers.py); the ten slowest are
# listed at the end. JOBS=1 runs them in this process, one after another (JOBS=N: N workers).
TEST_WORKERS = $(if $(filter command line environment,$(origin JOBS)),$(if $(filter 1,$(JOBS)),0,$(JOBS)),auto)
PYTEST := $(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup --durations=10
test: venv
	$(PYTEST) -m "not slow" $(PYTEST_ARGS)

# pytest's exit 5 (nothing collected, e.g. a -k that selects no slow test) is no failure
test-slow: venv
	$(PYTEST) -m slow $(PYTEST_ARGS) || [ $$? -eq 5 ]

ci:
	.ci/run

# ruff over the tree, mypy over gne/ (settings in pyproject.toml); both run, either fails it
lint: venv
	$(PY) -m ruff check .; r=$$?; $(PY) -m mypy gne/ || exit 1; exit $$r

bench: venv
	$(PY) bench/bench_planning.py
	$(PY) bench/bench_model_fit.py

clean-store:
	rm -rf mlflow.db mlartifacts

# --- report targets ---
# Paper artifacts defined in experiments/<name>.py: run what the MLflow store is missing
# (FINISHED runs with the same config hash are reused), then write
# experiments/results/<name>[.quick].md / .csv / .png. See docs/report.md.
#   make table1 SEEDS=0,1,2 QUICK=1 JOBS=2      GPU=1: also the rows marked as GPU work
#   THREADS=4 (torch threads per run; default 1: more pay only on an idle machine with
#              cores to spare, JOBS x THREADS <= cores)
#   make table6 DRY=1                            print the plan and the table; run and write nothing
#   URI=sqlite:////abs/m.db EXPERIMENT=name SET="budget=smoke" (extra overrides) OUT=prefix
#   ROWS="RSActor(n=100,L=10);MBPO" (only the rows whose label contains one of these, ;-separated)
SEEDS ?=
QUICK ?=
JOBS ?= 1
GPU ?=
THREADS ?=
DRY ?=
SET ?=
yes = $(filter 1 yes true,$(1))
REPORT_ARGS = $(if $(SEEDS),--seeds $(SEEDS)) $(if $(call yes,$(QUICK)),--quick) --jobs $(JOBS) \
	$(if $(THREADS),--threads $(THREADS)) \
	$(if $(call yes,$(GPU)),--gpu) $(if $(call yes,$(DRY)),--dry-run) \
	$(if $(URI),--uri $(URI)) $(if $(EXPERIMENT),--experiment $(EXPERIMENT)) \
	$(foreach s,$(SET),--set $(s)) $(if $(OUT),--out $(OUT)) $(if $(ROWS),--rows "$(ROWS)")

.PHONY: table1 table6 agent ablation future early beyond levers fig6 fig6b fig8 fig8t fig9 fig9_model fig10 frontier figures report
table1 table6 agent ablation future early beyond levers fig6 fig6b fig8 fig8t fig9 fig9_model fig10 frontier: venv
	$(PY) -m gne.report.make $@ $(REPORT_ARGS)

figures: venv
	$(PY) -m gne.report.make figures $(REPORT_ARGS)

# every committed table and figure made again, as DRY=1 does, from HEAD's run archive in a
# fresh temporary store and compared with its committed .md / .csv (gne/report/verify.py;
# docs/report.md); exit 1 on a difference or on runs missing from the archive
.PHONY: verify
verify: venv
	$(PY) -m gne.report.verify

# any runs of the store as a table + learning curves: make report FILTER="tags.`gne.env` = 'acrobot'"
export FILTER  # read by the shell as "$$FILTER": its backticks are not command substitution
report: venv
	$(PY) -m gne.report $(if $(URI),--uri $(URI)) $(if $(EXPERIMENT),--experiment $(EXPERIMENT)) \
		$(if $(FILTER),--filter "$$FILTER") --out experiments/results/report \
		--curves experiments/results/report.png

# The MLflow UI on the default store, the run archive restored into it first (a fresh clone
# opens on the runs behind the tables): 127.0.0.1 only, no authentication; Ctrl-C stops it.
#   make ui UI_PORT=5001 URI=sqlite:////abs/m.db
UI_PORT ?= 5000
.PHONY: ui
ui: venv
	$(PY) -m gne.report.ui --port $(UI_PORT) $(if $(URI),--uri $(URI))

# make ui on a fresh store, checked in headless chromium against the committed tables
# (bench/ui_check.py); exit 2, no browser to drive, is a skip it prints
.PHONY: ui-check
ui-check: venv
	$(PY) bench/ui_check.py || [ $$? -eq 2 ]
# --- end report targets ---

# --- tracking server targets ---
# An MLflow tracking server on PostgreSQL for many writers (docs/cluster.md): the cluster
# lives in .server/ (initdb on first use; PostgreSQL from Debian's packages if missing),
# artifacts in .server/artifacts, both on 127.0.0.1. Runs go to it with
# tracking.uri=http://127.0.0.1:$(SERVER_PORT).
#   make server SERVER_PORT=5050 PG_PORT=5433      make server-stop      make server-status
#   make server AUTH=1: MLflow's basic-auth app, the admin from MLFLOW_AUTH_ADMIN_PASSWORD
#   (docs/cluster.md); clients send MLFLOW_TRACKING_USERNAME / MLFLOW_TRACKING_PASSWORD
SERVER_PORT ?= 5050
PG_PORT ?= 5433
SERVER_DIR ?= .server
.PHONY: server server-stop server-status
server: venv
	$(PY) -c "import psycopg2" 2>/dev/null || $(PIP) install -q -e '.[cluster]'
	$(PY) -m gne.server start --dir $(SERVER_DIR) --port $(SERVER_PORT) --pg-port $(PG_PORT) $(if $(call yes,$(AUTH)),--auth)

server-stop:
	$(PY) -m gne.server stop --dir $(SERVER_DIR)

server-status:
	$(PY) -m gne.server status --dir $(SERVER_DIR)
# --- end tracking server targets ---

# --- campaign targets ---
# The digital twin of a gne.fit run (docs/campaign.md): held-out episodes, logged against
# predicted, and the error table.   make model-report RUN=runs:/<run_id> [URI=...] [OUT=prefix]
# (default reports/model_<id>, git-ignored)
.PHONY: model-report
model-report: venv
	$(PY) -m gne.report.model $(RUN) $(if $(URI),--uri $(URI)) $(if $(OUT),--out $(OUT))
# --- end campaign targets ---

# --- slurm targets ---
# A throwaway single-node Slurm cluster on this machine, to try hydra/launcher=slurm
# (docs/cluster.md): Slurm 22.05, munge and MariaDB (for sacct) from Debian's packages if
# missing, as root; everything in .slurm/ (git-ignored), each daemon on 127.0.0.1. Refused
# while any other Slurm runs here. Then:  export SLURM_CONF=$(CURDIR)/.slurm/slurm.conf
#   make slurm      make slurm-status      make slurm-stop      make slurm SLURM_DIR=/tmp/s
SLURM_DIR ?= .slurm
.PHONY: slurm slurm-stop slurm-status
slurm: venv
	$(PY) -m tests.slurm start --dir $(SLURM_DIR)

slurm-stop:
	$(PY) -m tests.slurm stop --dir $(SLURM_DIR)

slurm-status:
	$(PY) -m tests.slurm status --dir $(SLURM_DIR)
# --- end slurm targets ---
