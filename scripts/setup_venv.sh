# shellcheck shell=bash
# Source this (from bash) to get the project's venv ready and the environment set:
#
#   source scripts/setup_venv.sh
#
# 1. creates .venv (python3 -m venv) if it is missing or broken;
# 2. installs requirements.txt (it includes requirements-ros.txt) when either changed since
#    the last install (their sha256 is kept in .venv/.requirements.sha256), with uv when
#    it can be had (several times faster than pip on a fresh machine), else with pip;
# 3. installs this package (pip --no-deps --no-build-isolation --force-reinstall, from a
#    clean build dir) when one of its files changed since the last install (their sha256
#    is kept in .venv/.package.sha256), so what is installed matches the tree; the
#    installed modules keep their source's mtime, so numba's cache of compiled kernels
#    stays valid for every file that did not change.
# 4. leaves VENV=<repo>/.venv set and exports PATH (.venv/bin first), AMENT_PREFIX_PATH
#    (.venv first, so `ros2 run uw_arm ...` finds the package), ROS_DISTRO=jazzy (the
#    distribution of the wheels), and, unless already set, ROS_DOMAIN_ID (1 + $$ % 100),
#    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and RMW_IMPLEMENTATION=rmw_fastrtps_cpp.
#
# Kernels are not compiled here: a process compiles what it calls the first time and
# numba caches it (test.sh compiles them all first, with kernels.warm_up()).
# It does not cd and does not change shell options; on failure it returns non-zero.
# Only VENV is left besides the exported variables (helpers are unset at the end).

_uw_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd) || return 1
VENV="$_uw_root/.venv"
_uw_pip() { PIP_DISABLE_PIP_VERSION_CHECK=1 "$VENV/bin/python" -m pip "$@"; }

# 1. venv
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c '' 2>/dev/null; then
    echo "[setup] venv: $VENV" >&2
else
    echo "[setup] venv: creating $VENV" >&2
    rm -rf "$VENV"
    python3 -m venv "$VENV" || { echo "[setup] venv: python3 -m venv failed" >&2; return 1; }
fi

# 2. requirements, only when requirements.txt (or requirements-ros.txt, included) changed
_uw_sha=$(cat "$_uw_root/requirements.txt" "$_uw_root/requirements-ros.txt" | sha256sum \
              | cut -d' ' -f1) || return 1
if [ "$(cat "$VENV/.requirements.sha256" 2>/dev/null)" = "$_uw_sha" ]; then
    echo "[setup] requirements: unchanged, skipped" >&2
else
    echo "[setup] requirements: installing requirements.txt" >&2
    _uw_start=$SECONDS
    # uv with the system's certificates (as pip has them), else pip
    if { [ -x "$VENV/bin/uv" ] || _uw_pip install -q --progress-bar off uv==0.13.15; } \
            && UV_SYSTEM_CERTS=1 "$VENV/bin/uv" pip install -q --python "$VENV/bin/python" \
                -r "$_uw_root/requirements.txt"; then
        :
    else
        echo "[setup] requirements: uv failed (above), installing with pip" >&2
        _uw_pip install -q --progress-bar off -r "$_uw_root/requirements.txt" \
            || { echo "[setup] requirements: pip install failed" >&2; return 1; }
    fi
    echo "$_uw_sha" > "$VENV/.requirements.sha256"
    echo "[setup] requirements: installed in $((SECONDS - _uw_start)) s" >&2
fi

# 3. this package, only when one of its files changed since the last install
_uw_sha=$(cd "$_uw_root" && find setup.py setup.cfg package.xml resource launchers config \
              msg_defs uw_ocean_env uw_arm_sim uw_arm_controller -type f \
              ! -path '*/__pycache__/*' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum \
              | sha256sum | cut -d' ' -f1) || return 1
if [ "$(cat "$VENV/.package.sha256" 2>/dev/null)" = "$_uw_sha" ] \
        && [ -x "$VENV/lib/uw_arm/plant" ]; then
    echo "[setup] package: uw_arm unchanged since its install, skipped" >&2
else
    echo "[setup] package: installing uw_arm from $_uw_root" >&2
    rm -rf "$_uw_root/build" "$_uw_root"/*.egg-info
    _uw_pip install -q --no-deps --no-build-isolation --force-reinstall "$_uw_root"
    _uw_rc=$?
    rm -rf "$_uw_root/build" "$_uw_root"/*.egg-info
    [ "$_uw_rc" -eq 0 ] || { echo "[setup] package: pip install failed" >&2; return 1; }
    # The installed modules get their source's mtime: numba's cache of a module's
    # compiled kernels is keyed by it, so a kernel recompiles only when its file changed.
    (cd "$_uw_root" && "$VENV/bin/python" - <<'PY'
import os
from importlib.metadata import distribution

dist = distribution("uw_arm")
for path in dist.files or ():
    if path.parts[0] in ("uw_ocean_env", "uw_arm_sim", "uw_arm_controller") \
            and os.path.isfile(str(path)):
        source = os.stat(str(path))
        os.utime(dist.locate_file(path), ns=(source.st_atime_ns, source.st_mtime_ns))
PY
    ) || { echo "[setup] package: could not date the installed modules" >&2; return 1; }
    echo "$_uw_sha" > "$VENV/.package.sha256"
fi

# 4. environment
case ":$PATH:" in *":$VENV/bin:"*) ;; *) export PATH="$VENV/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in
    *":$VENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((1 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
echo "[setup] env: ROS_DOMAIN_ID=$ROS_DOMAIN_ID RMW_IMPLEMENTATION=$RMW_IMPLEMENTATION" \
    "ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2

unset _uw_root _uw_sha _uw_start _uw_rc
unset -f _uw_pip
