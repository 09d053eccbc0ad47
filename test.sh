#!/usr/bin/env bash
# ./test.sh [--quick] [pytest args...]
#
# Sets up .venv (scripts/setup_venv.sh), lints (ruff), type-checks the pure core (mypy),
# compiles the numba kernels once (cached after the first run), then runs the tests.
#
#   ./test.sh            every test, process tests too, two at a time (pytest-xdist);
#                        the slowest fifteen are named at the end
#   ./test.sh --quick    every test that starts no process, the slow ones left out:
#                        the pure core and the in-process node tests (-m "not process
#                        and not slow"), for the loop after each change
#
# Each test has a deadline (pytest-timeout, pyproject.toml): a test that hangs fails
# with every thread's stack printed, and the run goes on. ruff and mypy failures do
# not stop the tests from running, but make the exit non-zero.
set -euo pipefail
cd "$(dirname "$0")"

selection=()
workers=(-n 2 --durations=15)  # the 15 slowest printed at the end: where the time goes
if [ "${1:-}" = "--quick" ]; then
    shift
    selection=(-m "not process and not slow")
    workers=()  # one process: two workers would cost more in start-up than they save
fi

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

# numba's caches: the tree's modules (what this directory's pytest imports) and the
# installed ones (what the executables run, python -P)
for where in "-c" "-P -c"; do
    # shellcheck disable=SC2086
    "$VENV/bin/python" $where "from uw_arm_sim.model import kernels, warm_up; \
print(f'[test] kernels of {kernels.__file__} compiled or loaded in {warm_up.every_kernel():.1f} s')" \
        >&2 || failed+=("kernels warm-up")
done

echo "[test] pytest -q ${workers[*]} ${selection[*]}${*:+ $*} (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)" >&2
"$VENV/bin/python" -m pytest -q "${workers[@]}" "${selection[@]}" "$@" \
    || failed+=("pytest (exit $?)")

if [ "${#failed[@]}" -gt 0 ]; then
    echo "[test] FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "[test] all passed" >&2
