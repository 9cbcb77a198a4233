# Source this file (bash) to put the project environment on the shell:
#   source setup.bash
# venv (ROS 2 Jazzy wheels + numerics), the colcon overlay, and the project's
# commands (`gmrt`, `ros2` when no real ros2cli is installed).
_gmrt_root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ ! -f "$_gmrt_root/install/setup.bash" ]; then
    echo "gmrt: no build yet; run 'make build' (or 'make run') first" >&2
    return 1 2>/dev/null || exit 1
fi
source "$_gmrt_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_gmrt_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
source "$_gmrt_root/install/setup.bash"
# install/setup.bash prepends the overlay; the venv must stay on the path too.
export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:$_gmrt_root/.venv"
export GMRT_ROOT="$_gmrt_root"
export MPLBACKEND=Agg
export PATH="$_gmrt_root/bin:$PATH"
unset _gmrt_root
