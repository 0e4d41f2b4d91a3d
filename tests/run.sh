#!/usr/bin/env bash
# The test command of the README: builds what the tests need, checks, then runs them.
# - a virtual environment in .venv with csm2map and its [test] extras (re-used when there);
# - Debian's chromium for the browser tests when it is missing (as root, or through sudo);
# - ruff (lint) and mypy (the engine's types, pyproject.toml [tool.mypy]): either failing
#   fails the run;
# - pytest over tests/ (extra arguments are passed on, e.g. -m "not browser").
# `--checks-only` stops after ruff and mypy. CSM2MAP_REQUIRE_DATA=1 (.ci/run sets it)
# makes missing test data, a missing browser and any skip not on the allow-list of
# tests/conftest.py fail the run.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import csm2map_core, pytest, playwright, panel, mypy" 2>/dev/null \
   || [ pyproject.toml -nt .venv/.installed ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[test]'
  touch .venv/.installed
fi

echo "ruff check ." >&2
.venv/bin/ruff check .
echo "mypy (csm2map_core)" >&2
.venv/bin/mypy
if [ "${1:-}" = "--checks-only" ]; then
  exit 0
fi

if [ ! -x /usr/bin/chromium ] && [ -x .ci/install-browser ]; then
  if [ "$(id -u)" = 0 ] || command -v sudo >/dev/null 2>&1; then
    .ci/install-browser
  fi
fi
exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@"
