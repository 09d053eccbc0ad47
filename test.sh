#!/usr/bin/env bash
# Set up .venv (scripts/setup_venv.sh), lint (ruff), type-check the pure core (mypy),
# then run the tests: ./test.sh [pytest args...]
# ruff and mypy failures do not stop the tests from running, but make the exit non-zero.
set -euo pipefail
cd "$(dirname "$0")"
source scripts/setup_venv.sh

failed=()

echo "[test] ruff check ." >&2
"$VENV/bin/ruff" check . || failed+=(ruff)

# mypy on those files of [tool.mypy] files (pyproject.toml) that exist
mapfile -t mypy_files < <("$VENV/bin/python" - <<'PY'
import os
import tomllib

with open("pyproject.toml", "rb") as f:
    files = tomllib.load(f)["tool"]["mypy"]["files"]
for path in files:
    if os.path.exists(path):
        print(path)
PY
)
if [ "${#mypy_files[@]}" -gt 0 ]; then
    echo "[test] mypy ${mypy_files[*]}" >&2
    "$VENV/bin/mypy" "${mypy_files[@]}" || failed+=(mypy)
else
    echo "[test] mypy: none of the [tool.mypy] files exist yet, skipped" >&2
fi

echo "[test] pytest -q${*:+ $*} (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)" >&2
"$VENV/bin/python" -m pytest -q "$@" || failed+=("pytest (exit $?)")

if [ "${#failed[@]}" -gt 0 ]; then
    echo "[test] FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "[test] all passed" >&2
