#!/usr/bin/env bash
# The test command of the README: builds what the tests need, then runs them.
# - a virtual environment in .venv with csm2map and its [test] extras (re-used when there);
# - Debian's chromium for the browser tests, when running as root and it is missing;
# - pytest over tests/ (extra arguments are passed on, e.g. -m "not browser").
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import csm2map_core, pytest, playwright, panel" 2>/dev/null \
   || [ pyproject.toml -nt .venv/.installed ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e '.[test]'
  touch .venv/.installed
fi
if [ ! -x /usr/bin/chromium ] && [ "$(id -u)" = 0 ] && [ -x .ci/install-browser ]; then
  .ci/install-browser
fi
exec .venv/bin/python -m pytest -q -p no:cacheprovider "$@"
