#!/usr/bin/env bash
# The main job: builds granflow, starts the server with its embedded store, submits
# the paper's fig. 3 case (a layered bed melting under shear) with curl and watches
# its event stream live until it ends, then leaves the server up for the dashboard
# at http://127.0.0.1:8080/ until ctrl-c.   Env: GRANFLOW_DATA (./granflow-data),
# GRANFLOW_PORT (8080), GRANFLOW_GRPC_PORT (50051), GRANFLOW_SPEC
# (examples/fig3-layered.json), GRANFLOW_TOKEN (none: the server wants none; set, it
# wants it and every request here sends it).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${GRANFLOW_DATA:-./granflow-data}
port=${GRANFLOW_PORT:-8080}
grpc_port=${GRANFLOW_GRPC_PORT:-50051}
spec=${GRANFLOW_SPEC:-examples/fig3-layered.json}
base="http://127.0.0.1:$port"
# the server's token, sent with every request (none is sent when none is set)
auth=()
[ -n "${GRANFLOW_TOKEN:-}" ] && auth=(-H "Authorization: Bearer $GRANFLOW_TOKEN")

cargo build --release --quiet
./target/release/granflow serve --data "$data" --http "127.0.0.1:$port" --grpc "127.0.0.1:$grpc_port" &
server=$!
trap 'kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true' EXIT
until curl -sf "$base/healthz" >/dev/null; do
  kill -0 "$server" 2>/dev/null || { echo "the server did not start" >&2; exit 1; }
  sleep 0.2
done

echo "== submitting $spec"
job=$(curl -sf "${auth[@]}" -XPOST "$base/v1/jobs" -H 'Content-Type: application/json' --data @"$spec" |
  sed -n 's/.*"id":"\([^"]*\)".*/\1/p')
echo "== $job: live events (also plotted at $base/), stress rows shortened"
curl -sN "${auth[@]}" "$base/v1/jobs/$job/events" |
  awk '/^event:/ { kind = $2 } /^data:/ { print kind ": " substr($0, 7, 140); fflush() }'
echo "== summary ($base/v1/jobs/$job/results; files in $data/jobs/$job/)"
curl -sf "${auth[@]}" "$base/v1/jobs/$job/results" | head -30
echo "== the server stays up for the dashboard at $base/ — ctrl-c stops it"
wait "$server"
