#!/usr/bin/env bash
# Property-based API tests of openapi.yaml against a live mdle-server (schemathesis, PyPI).
# Builds the server, starts it on 127.0.0.1 with an in-memory database, runs
# schemathesis bounded in time, stops the server; exits non-zero on any failure.
# Usage: bash .ci/schemathesis.sh   (SCHEMATHESIS_MAX_TIME / SCHEMATHESIS_MAX_EXAMPLES to tune)
set -euo pipefail
cd "$(dirname "$0")/.."

MAX_TIME="${SCHEMATHESIS_MAX_TIME:-120}"
MAX_EXAMPLES="${SCHEMATHESIS_MAX_EXAMPLES:-25}"
VERSION="${SCHEMATHESIS_VERSION:-4.32.5}"

if ! command -v schemathesis >/dev/null 2>&1 || ! schemathesis --version 2>/dev/null | grep -q "$VERSION"; then
  python3 -m pip install --quiet --disable-pip-version-check "schemathesis==$VERSION"
fi

cargo build --quiet -p mdle-server --bin mdle-server

# A free port on the loopback interface.
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')"
LOG="$(mktemp -t mdle-schemathesis-server.XXXXXX.log)"
MDLE_LISTEN="127.0.0.1:$PORT" DATABASE_URL="sqlite::memory:" MDLE_MISSION_DEADLINE=5 MDLE_WORKERS=2 \
  RUST_LOG="warn" ./target/debug/mdle-server serve >"$LOG" 2>&1 &
SERVER=$!
cleanup() {
  kill "$SERVER" 2>/dev/null || true
  wait "$SERVER" 2>/dev/null || true
}
trap cleanup EXIT

for _ in $(seq 1 100); do
  if curl -fsS "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1; then break; fi
  sleep 0.1
done

# One worker: with two, CPython 3.11.7's ast module (used by hypothesis to
# describe lambdas) races across threads ("AST constructor recursion depth
# mismatch"), a runtime error of the tool, not of the API.
status=0
# The budget beyond --max-time: with negative_data_rejection schemathesis
# spends about a minute after its last request on the oversized bodies it
# generated (arrays over maxItems, refused with 413).
timeout --kill-after=10 $((MAX_TIME + 240)) schemathesis --config-file .ci/schemathesis.toml run "http://127.0.0.1:$PORT/openapi.yaml" \
  --checks not_a_server_error,status_code_conformance,content_type_conformance,response_headers_conformance,response_schema_conformance,negative_data_rejection \
  --max-examples "$MAX_EXAMPLES" \
  --max-time "$MAX_TIME" \
  --workers 1 \
  --request-timeout 45 \
  --phases examples,coverage,fuzzing \
  --suppress-health-check all \
  --no-color || status=$?

if ! kill -0 "$SERVER" 2>/dev/null; then
  echo "schemathesis.sh: the server died during the run; its log:" >&2
  tail -50 "$LOG" >&2
  status=1
fi
if grep -q "panicked" "$LOG"; then
  echo "schemathesis.sh: the server panicked:" >&2
  grep -A5 "panicked" "$LOG" | head -40 >&2
  status=1
fi
exit "$status"
