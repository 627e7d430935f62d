#!/bin/bash
# Wall time and plan digest of one problem with 2 local workers, 1 local +
# 1 remote, 2 remote (Zenoh over loopback), and 2 remote behind a link that
# delays every byte DELAY_MS each way (scripts/delay_proxy.py; `tc netem`
# is not in every kernel), one after the other in one run. Every plan is
# validated; the digests must be equal.
#
#   scripts/bench_remote.sh [PROBLEM] [DELAY_MS]   (after cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/.."
F=$PWD/target/release/filament
P=${1:-../shared/problems/extrusion/duck.json}
DELAY=${2:-5}
OUT=$(mktemp -d)
head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$OUT/secret"
port() { python3 -c 'import socket;s=socket.socket();s.bind(("127.0.0.1",0));print(s.getsockname()[1])'; }
digest() {
    python3 - "$1" <<'PY'
import hashlib, json, sys
p = json.load(open(sys.argv[1]))
print(hashlib.sha256(json.dumps([p["sequence"], p["motions"]]).encode()).hexdigest()[:16],
      "complete" if p["complete"] else "PARTIAL")
PY
}
# run TAG LOCAL REMOTE [CONNECT_PORT_OFFSET_PROXY]
run() {
    local tag=$1 nl=$2 nr=$3 delay=${4:-0}
    local lp cp args ws=() px=
    lp=$(port); cp=$lp
    if [ "$delay" != 0 ]; then
        cp=$(port)
        python3 scripts/delay_proxy.py "$cp" 127.0.0.1 "$lp" "$delay" 2>/dev/null & px=$!
    fi
    args=(plan "$P" -q --workers "$nl" --run "bench-${tag//[^a-z0-9]/}-$$" -o "$OUT/$tag.plan.json" --wait-for-workers 2)
    [ "$nr" -gt 0 ] && args+=(--listen "tcp/127.0.0.1:$lp" --secret-file "$OUT/secret")
    local s e
    s=$(date +%s.%N)
    "$F" "${args[@]}" > "$OUT/$tag.log" 2>&1 &
    local pid=$!
    for k in $(seq 1 "$nr"); do
        "$F" worker --quiet --connect "tcp/127.0.0.1:$cp" --run "bench-${tag//[^a-z0-9]/}-$$" \
            --secret-file "$OUT/secret" --cache-dir "$OUT/cache-$tag-$k" & ws+=($!)
    done
    wait "$pid"; e=$(date +%s.%N)
    for w in "${ws[@]}"; do wait "$w"; done
    [ -n "$px" ] && kill "$px"
    local v=INVALID
    "$F" validate "$OUT/$tag.plan.json" > /dev/null 2>&1 && v=valid
    printf '%-22s wall %6.1f s   %s   %s\n' "$tag" "$(python3 -c "print($e - $s)")" "$(digest "$OUT/$tag.plan.json")" "$v"
}
run "2 local" 2 0
run "1 local + 1 remote" 1 1
run "2 remote" 0 2
run "2 remote, ${DELAY} ms" 0 2 "$DELAY"
rm -rf "$OUT"
