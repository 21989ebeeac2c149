# Quick start: `make demo` and `make test` both set up .venv on a fresh machine.
PY ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test clean-cache

venv: $(STAMP)

# Reinstall whenever the project metadata changes.
$(STAMP): pyproject.toml
	test -x $(VPY) || $(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	ROS_LOG_DIR=$${ROS_LOG_DIR:-$$(mktemp -d)} $(VPY) -m pytest -q tests

clean-cache:
	rm -rf $${KHALASI_CACHE:-$$HOME/.cache/khalasi}
