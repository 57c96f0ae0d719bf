#!/usr/bin/env bash
# Run an executable of occgrid_ism as `ros2 run occgrid_ism EXECUTABLE [ARGS]` does, on either
# path: `ros2 run` where a ROS 2 Jazzy is sourced, else the same installed file (the pip wheels
# have no ros2 CLI). The environment is set up first (scripts/env.sh), on your ROS_DOMAIN_ID (or
# ROS's default 0), so it meets the nodes of your other shells and of bringup.sh.
#
#   scripts/run.sh EXECUTABLE [ARGS]    e.g. scripts/run.sh map_from_bag BAG --params-file FILE
#   scripts/run.sh                      lists the executables
set -euo pipefail
# shellcheck source=env.sh
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
occgrid_ism_shell_setup
if [ $# -eq 0 ] || [ "$1" = -h ] || [ "$1" = --help ]; then
  sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'
  prefix="$(python3 -c 'from ament_index_python.packages import get_package_prefix as p; print(p("occgrid_ism"))')"
  echo "executables: $(ls "$prefix/lib/occgrid_ism" | tr '\n' ' ')"
  exit 0
fi
occgrid_ism_exec "$@"
