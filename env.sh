# The project's one environment entry. Source it (bash/zsh) before running anything by hand:
#
#   source env.sh          # then e.g.:  install/quad_mpc/lib/quad_mpc/sim_node --ros-args ...
#
# It activates .venv, sources the colcon install tree, and selects quad_mpc's loopback-only Fast DDS
# profile (opt out with QUAD_MPC_DDS_PROFILE=system before sourcing). Run scripts/bootstrap.sh
# (or `make build`) first; `scripts/run.sh CMD...` does both and runs CMD.
_qm_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -f "$_qm_root/install/setup.bash" ] || [ ! -x "$_qm_root/.venv/bin/python" ]; then
  echo "quad_mpc: not built yet; run $_qm_root/scripts/bootstrap.sh first" >&2
else
  export VIRTUAL_ENV="$_qm_root/.venv"
  case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  # colcon's setup scripts reference unset variables; keep a caller's `set -u` from tripping.
  _qm_nounset=0; case $- in *u*) _qm_nounset=1; set +u ;; esac
  # shellcheck disable=SC1091
  . "$_qm_root/install/setup.bash"
  [ "$_qm_nounset" = 1 ] && set -u
  export PATH="$_qm_root/install/quad_mpc/lib/quad_mpc:$PATH"
  # The DDS profile, chosen where every node process chooses it (quad_mpc/ros/dds.py).
  if _qm_dds="$(cd "$_qm_root" && "$VIRTUAL_ENV/bin/python" -m quad_mpc.ros.dds)"; then
    eval "$_qm_dds"
  fi
  unset _qm_nounset _qm_dds
fi
unset _qm_root
