#!/usr/bin/env bash
# Load benchmark (not a test): N concurrent `excaval drive` sessions (smooth
# operator, one whole Arc Swipe session each) against one server on this
# machine. Reports how many sessions completed, the tick lateness from the
# server's /metrics histogram, and the setpoint → first reflecting `state`
# latency the clients measured.
# Usage: bash benches/load.sh [N]   (or: make load SESSIONS=N)
set -euo pipefail
N=${1:-300}
BIN=${EXCAVAL_BIN:-target/release/excaval}
DIR=$(mktemp -d)
trap 'kill $PID 2>/dev/null || true; rm -rf "$DIR"' EXIT
"$BIN" serve --addr 127.0.0.1:0 --db "$DIR/load.db" --instructor-token load --open-enrolment 2> "$DIR/server.log" &
PID=$!
for _ in $(seq 100); do
  ADDR=$(grep -o 'addr=[0-9.:]*' "$DIR/server.log" | head -1 | cut -d= -f2 || true)
  [ -n "$ADDR" ] && break
  sleep 0.1
done
# Ticks before the load, to count only the run's own.
before=$(curl -s "http://$ADDR/metrics")
cpu() { awk '{print $14 + $15}' "/proc/$PID/stat"; }   # server CPU, clock ticks
cpu0=$(cpu)
start=$(date +%s.%N)
"$BIN" drive --url "ws://$ADDR/ws" --sessions "$N" --json > "$DIR/drive.jsonl" 2> "$DIR/drive.log" || true
end=$(date +%s.%N)
after=$(curl -s "http://$ADDR/metrics")
cpu1=$(cpu)
python3 - "$N" "$DIR/drive.jsonl" "$start" "$end" "$cpu0" "$cpu1" "$(getconf CLK_TCK)" <<PY
import json, sys
n, path, t0, t1 = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
server_cpu = (float(sys.argv[6]) - float(sys.argv[5])) / float(sys.argv[7])
def metrics(text):
    out = {}
    for line in text.splitlines():
        if line and not line.startswith('#'):
            k, v = line.rsplit(' ', 1)
            out[k] = float(v)
    return out
b, a = metrics('''$before'''), metrics('''$after''')
d = lambda k: a.get(k, 0) - b.get(k, 0)
ticks = d('excaval_ticks_total')
buckets = [(le, d(f'excaval_tick_lateness_ms_bucket{{le="{le}"}}')) for le in ['1', '2', '5', '10', '20', '+Inf']]
p99 = next((le for le, c in buckets if ticks and c / ticks >= 0.99), '+Inf')
rows = [json.loads(l) for l in open(path) if l.strip()]
done = sum(1 for r in rows if r['status'] == 'completed')
lat = sorted(x for r in rows for x in r['latencies_ms'])
q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))] if lat else float('nan')
print(f'sessions asked {n}, completed {done}, wall {t1 - t0:.0f} s')
print(f'ticks {ticks:.0f}, late (>5 ms) {d("excaval_late_ticks_total"):.0f} ({100 * d("excaval_late_ticks_total") / max(ticks, 1):.2f} %), p99 tick lateness <= {p99} ms')
print('lateness histogram (cumulative):', ', '.join(f'<{le} ms: {100 * c / max(ticks, 1):.1f} %' for le, c in buckets))
print(f'server CPU {server_cpu:.1f} s = {server_cpu / (t1 - t0):.2f} cores; {1e6 * server_cpu / max(ticks, 1):.1f} us per session tick')
print(f'setpoint -> state latency: p50 {q(0.5):.1f} ms, p99 {q(0.99):.1f} ms over {len(lat)} setpoints')
PY
