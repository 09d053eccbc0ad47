# shellcheck shell=bash
# Source this (from bash) to get the project's venv ready and the environment set:
#
#   source scripts/setup_venv.sh
#
# 1. creates .venv (python3 -m venv) if it is missing or broken;
# 2. installs requirements.txt into it when that file changed since the last install
#    (sha256 kept in .venv/.requirements.sha256);
# 3. always reinstalls this package (pip --no-deps --no-build-isolation --force-reinstall),
#    so what is installed matches the tree, with no stale build/ or *.egg-info left;
# 4. leaves VENV=<repo>/.venv set and exports PATH (.venv/bin first), AMENT_PREFIX_PATH
#    (.venv first, so `ros2 run uw_arm ...` finds the package), and, unless already set,
#    ROS_DOMAIN_ID (1 + $$ % 100), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
#    RMW_IMPLEMENTATION=rmw_fastrtps_cpp.
#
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

# 2. requirements, only when requirements.txt changed
_uw_sha=$(sha256sum "$_uw_root/requirements.txt" | cut -d' ' -f1) || return 1
if [ "$(cat "$VENV/.requirements.sha256" 2>/dev/null)" = "$_uw_sha" ]; then
    echo "[setup] requirements: unchanged, skipped" >&2
else
    echo "[setup] requirements: installing requirements.txt (first time takes a few minutes)" >&2
    _uw_pip install -q --progress-bar off -r "$_uw_root/requirements.txt" \
        || { echo "[setup] requirements: pip install failed" >&2; return 1; }
    echo "$_uw_sha" > "$VENV/.requirements.sha256"
fi

# 3. this package, always, from a clean build dir
echo "[setup] package: installing uw_arm from $_uw_root" >&2
rm -rf "$_uw_root/build" "$_uw_root"/*.egg-info
_uw_pip install -q --no-deps --no-build-isolation --force-reinstall "$_uw_root"
_uw_rc=$?
rm -rf "$_uw_root/build" "$_uw_root"/*.egg-info
[ "$_uw_rc" -eq 0 ] || { echo "[setup] package: pip install failed" >&2; return 1; }
# numba compiles the n-link kernels into the installed package's cache now (~20 s after
# an install), not in a node's first step (from /, so that the installed copy is warmed)
(cd / && "$VENV/bin/python" -c "from uw_arm_sim.model import kernels; \
print(f'[setup] kernels: {kernels.__file__} compiled or loaded in {kernels.warm_up():.1f} s')") \
    >&2 || { echo "[setup] kernels: warm-up failed" >&2; return 1; }

# 4. environment
case ":$PATH:" in *":$VENV/bin:"*) ;; *) export PATH="$VENV/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in
    *":$VENV:"*) ;;
    *) export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((1 + $$ % 100))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
echo "[setup] env: ROS_DOMAIN_ID=$ROS_DOMAIN_ID RMW_IMPLEMENTATION=$RMW_IMPLEMENTATION" \
    "ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2

unset _uw_root _uw_sha _uw_rc
unset -f _uw_pip
