# The two set-up commands of the README: `make run` and `make test`.
# Each creates .venv with python3 -m venv when it is missing, installs zerog
# (editable) with the extras it needs, then runs.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: run test docs clean chromium

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Stamp files: reinstall only when pyproject.toml changes.
$(VENV)/.installed-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed-run

$(VENV)/.installed-docs: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $@

run: $(VENV)/.installed-run
	$(BIN)/zerog run

# The report's browser tests need Debian's chromium and chromium-driver: installed here where they are
# absent and this is root on a system with apt-get; otherwise a one-line note (those tests then say why they skip).
chromium:
	@if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing Debian chromium and chromium-driver for the report's browser tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; \
	else echo "note: /usr/bin/chromium or /usr/bin/chromedriver is absent and cannot be installed here (needs root and apt-get): the report's browser tests will be skipped, saying so"; fi

test: $(VENV)/.installed-test chromium
	$(BIN)/zerog run
	$(BIN)/python -m pytest -n auto --dist loadfile

# The documentation site (mkdocs.yml): strict, so a broken reference or link, or a tutorial that raises, fails it.
docs: $(VENV)/.installed-docs
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) zerog-out .pytest_cache site
