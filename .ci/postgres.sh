#!/usr/bin/env bash
# Starts a throwaway PostgreSQL cluster for the tests and prints its URL on
# the last line: Debian's postgresql (installed when missing), initdb in a
# temporary folder owned by a non-root user, a free port on 127.0.0.1.
# Usage: url=$(bash .ci/postgres.sh DIR)   (stop: bash DIR/stop.sh; again: bash DIR/start.sh)
set -euo pipefail
dir="${1:?usage: postgres.sh DIR}"
bindir=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1 || true)
if [ -z "$bindir" ] || [ ! -x "$bindir/initdb" ]; then
  sudo=""
  if [ "$(id -u)" != 0 ]; then sudo="sudo"; fi
  $sudo apt-get update >&2
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y postgresql >&2
  bindir=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
fi
# initdb refuses to run as root: the cluster belongs to an unprivileged user.
run=()
owner="$(id -un)"
if [ "$(id -u)" = 0 ]; then
  owner=mdle-pg
  id "$owner" >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin "$owner"
  run=(runuser -u "$owner" --)
fi
mkdir -p "$dir"
chmod 0777 "$dir"
rm -rf "$dir/data"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"${run[@]}" "$bindir/initdb" -D "$dir/data" -U mdle --auth=trust -E UTF8 --locale=C.UTF-8 >"$dir/initdb.log" 2>&1 \
  || { cat "$dir/initdb.log" >&2; exit 1; }
opts="-c listen_addresses=127.0.0.1 -p $port -k $dir -c max_connections=300 -c fsync=off -c synchronous_commit=off -c full_page_writes=off"
# start.sh and stop.sh in DIR start and stop this cluster again (tests stop
# it under a running server).
printf '%q ' "${run[@]}" "$bindir/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -o "$opts" start >"$dir/start.sh"
printf '%q ' "${run[@]}" "$bindir/pg_ctl" -D "$dir/data" -m immediate stop >"$dir/stop.sh"
bash "$dir/start.sh" >&2 || { cat "$dir/server.log" >&2; exit 1; }
echo "postgres://mdle@127.0.0.1:$port/postgres"
