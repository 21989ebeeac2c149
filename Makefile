# Quick start: `make demo` and `make test` both set up .venv on a fresh machine.
PY ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test demo paper paper-quick generalisation clean-cache

venv: $(STAMP)

# Reinstall whenever the project metadata changes.
$(STAMP): pyproject.toml
	test -x $(VPY) || $(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -e '.[test,ray]'
	touch $(STAMP)

# The test files run side by side on TEST_WORKERS processes (pytest-xdist; one file per worker keeps each
# module's fixtures to one process; ROS tests take their own ROS_DOMAIN_ID). TEST_WORKERS=0: one process.
TEST_WORKERS ?= auto
test: $(STAMP)
	ROS_LOG_DIR=$${ROS_LOG_DIR:-$$(mktemp -d)} $(VPY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile tests

# One whole mission through the ROS node graph (default flow, shipped policy, seed 0):
# bag, trajectory picture and summary in $(DEMO_OUT). DEMO_ARGS e.g. --seed 3 --flow double_gyre.
ifndef DEMO_OUT
DEMO_OUT := runs/demo-$(shell date +%Y%m%d-%H%M%S)
endif
demo: $(STAMP)
	$(VPY) -m khalasi_bringup mission --flow single_cylinder --seed 0 --out $(DEMO_OUT) $(DEMO_ARGS)
	@echo "bag:     $(DEMO_OUT)/bag   (python -m khalasi_bringup info $(DEMO_OUT)/bag; Foxglove opens $(DEMO_OUT)/bag/bag.mcap)"
	@echo "picture: $(DEMO_OUT)/trajectory.png"

# The paper's tables and figures into results/ (scripts/paper.py; PAPER_ARGS e.g. --no-oracle).
# Full scale: <= 30 min on a 2-core machine without the oracle; paper-quick: a few episodes (CI).
paper: $(STAMP)
	$(VPY) scripts/paper.py $(PAPER_ARGS)

paper-quick: $(STAMP)
	$(VPY) scripts/paper.py --quick $(PAPER_ARGS)

# Issue 17's generalisation benchmark and robustness curves alone (khalasi_policy.generalisation; GEN_ARGS e.g.
# --policy FILE.pt --workers 2; hours at full scale, A* flies every episode). `make paper PAPER_ARGS=--generalisation`
# runs them after the paper's tables.
generalisation: $(STAMP)
	$(VPY) -m khalasi_policy.generalisation --part both $(GEN_ARGS)

clean-cache:
	rm -rf $${KHALASI_CACHE:-$$HOME/.cache/khalasi}
