#!/usr/bin/env bash
# A Python client generated from openapi.yaml (openapi-python-client, PyPI),
# tried as a new user would (docs/http.md, "Generating a client"): generates
# it, starts mdle-server on 127.0.0.1 with an in-memory database and a token,
# and runs .ci/pyclient.py with it (every example, typed answers).
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION="${OPENAPI_PYTHON_CLIENT_VERSION:-0.29.1}"
if ! openapi-python-client --version 2>/dev/null | grep -q "$VERSION"; then
  python3 -m pip install --quiet --disable-pip-version-check "openapi-python-client==$VERSION"
fi
# What the generated package itself imports.
python3 -c "import httpx, attrs, dateutil" 2>/dev/null \
  || python3 -m pip install --quiet --disable-pip-version-check httpx attrs python-dateutil
work="$(mktemp -d "${TMPDIR:-/tmp}/mdle-pyclient.XXXXXX")"
openapi-python-client generate --path openapi.yaml --output-path "$work/client" >"$work/generate.log" 2>&1 \
  || { cat "$work/generate.log"; exit 1; }
cargo build --quiet -p mdle-server --bin mdle-server
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')"
MDLE_LISTEN="127.0.0.1:$PORT" DATABASE_URL="sqlite::memory:" MDLE_TOKEN=pyclient RUST_LOG=warn \
  ./target/debug/mdle-server serve >"$work/server.log" 2>&1 &
SERVER=$!
cleanup() {
  kill "$SERVER" 2>/dev/null || true
  wait "$SERVER" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
for _ in $(seq 1 100); do
  if curl -fsS "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1; then break; fi
  sleep 0.1
done
python3 .ci/pyclient.py "http://127.0.0.1:$PORT" "$work/client" examples pyclient
