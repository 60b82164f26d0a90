#!/usr/bin/env bash
# The firmware run as a test (called by `make firmware-test`): builds the host CLI and the
# firmware, plays every golden pattern (tests/golden/supervise/*.json, in device form)
# on the firmware under qemu-system-arm (mps2-an386), and checks that the pulses and
# events it emits are byte for byte those of `myostim pattern supervise` on the host for
# the same bytes, and that its f32 knee observer prints exactly the host's f32 states
# (tests/golden/firmware/*.knee_f32.txt); then runs the fault cases (corrupted patterns,
# limits violated, a starved watchdog, a latched emergency stop, a panic, bad command
# lines) and checks exit statuses and that nothing is emitted when it must not be; last,
# checks the firmware's budgets (below).
#
# Budgets (docs/firmware.md, "Budgets"), checked for every firmware ELF the test runs:
#   flash: text + data (`size`) at most FLASH_BUDGET bytes;
#   RAM: data + bss (`size`) plus the deepest stack of all its runs (the painted stack's
#        high-water mark, the log's `m,stack_peak_bytes` line) at most RAM_BUDGET bytes;
#   instructions (exact counts under QEMU with the project's TCG plugin,
#        tools/qemu-insncount, through firmware/insncount.sh), on the runs made with
#        `run_counted`: every region of a kind at most its budget in REGION_BUDGET.
# To add a firmware: build it, give its ELF to `run`/`run_counted` (RUN_ELF=...), and
# add it to `elves` so that its size and RAM are checked.
#
# Usage: firmware/qemu-test.sh   (from anywhere). Binaries are found where cargo puts
# them (CARGO_TARGET_DIR honoured); its files go to TARGET/firmware-test.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
fw="$root/firmware"
cargo=${CARGO:-cargo}

FLASH_BUDGET=$((96 * 1024))
RAM_BUDGET=$((40 * 1024))
declare -A REGION_BUDGET=([tick]=2000 [knee_step]=4000)

# need COMMAND PACKAGE: installs the Debian package with apt-get when COMMAND is missing.
need() {
  command -v "$1" >/dev/null && return 0
  if [ "$(id -u)" != 0 ]; then echo "$1 is missing and this is not root: apt-get install $2" >&2; exit 1; fi
  echo "installing $2"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$2" >/dev/null
}
need qemu-system-arm qemu-system-arm
need size binutils
need python3 python3

# The target directory of the cargo workspace in $1 (CARGO_TARGET_DIR, a config's
# build.target-dir, or DIR/target).
target_dir() {
  (cd "$1" && $cargo metadata --format-version 1 --no-deps) |
    python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])'
}
(cd "$root" && $cargo build --release -q -p myostim-cli)
(cd "$fw" && $cargo build --release -q)
root_target=$(target_dir "$root")
cli="$root_target/release/myostim"
elf="$(target_dir "$fw")/thumbv7em-none-eabihf/release/myostim-fw"
out="$root_target/firmware-test"
rm -rf "$out"; mkdir -p "$out"
# The firmware ELFs whose flash and RAM are checked at the end.
elves=("$elf")

passed=0; failed=0
ok() { passed=$((passed + 1)); echo "ok   $1"; }
fail() { failed=$((failed + 1)); echo "FAIL $1" >&2; }

# run NAME [FIRMWARE ARGS...]: runs the firmware $RUN_ELF (default: myostim-fw), log in
# $out/NAME.log, QEMU's stderr in $out/NAME.stderr, status in $rc. The stack peak of the
# run, when its log has one, counts towards its ELF's RAM budget.
# run_counted NAME [FIRMWARE ARGS...]: the same with the instruction counter; the counts
# (insncount.sh's summary) in $out/NAME.insns, each region kind checked against its budget.
declare -A stack_peak stack_peak_run
run() { run_qemu "" "$@"; }
run_counted() {
  local name=$1 e=${RUN_ELF:-$elf}
  run_qemu "$("$fw/insncount.sh" --plugin "$e")" "$@"
  if ! "$fw/insncount.sh" --summary "$e" "$out/$name.stderr" >"$out/$name.insns"; then
    fail "$name: no instruction counts ($out/$name.stderr)"; return
  fi
  local kind n max regions=0
  while read -r kind n _ _ max; do
    kind=${kind%:}; [ "$kind" = "${kind#total_insns}" ] || continue
    n=${n#regions=}; max=${max#max=}; regions=$((regions + 1))
    local budget=${REGION_BUDGET[$kind]:-}
    [ -n "$budget" ] || { fail "$name: no budget for the region kind '$kind'"; continue; }
    [ "$max" -le "$budget" ] && ok "$name: every $kind within $budget instructions ($n, at most $max)" \
      || fail "$name: a $kind took $max instructions, over its budget of $budget ($out/$name.insns)"
  done <"$out/$name.insns"
  [ "$regions" -gt 0 ] || fail "$name: no measured region (no marker functions in $e, or none reached)"
}
run_qemu() {
  local plugin=$1 name=$2 e=${RUN_ELF:-$elf}; shift 2
  local semi="enable=on,target=native,arg=$(basename "$e")"
  for a in "$@"; do semi="$semi,arg=$a"; done
  local p=(); [ -z "$plugin" ] || p=(-plugin "$plugin")
  set +e
  timeout 120 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config "$semi" "${p[@]}" -kernel "$e" >"$out/$name.log" 2>"$out/$name.stderr"
  rc=$?
  set -e
  local peak; peak=$(sed -n 's/^m,stack_peak_bytes \([0-9]*\)$/\1/p' "$out/$name.log")
  if [ -n "$peak" ] && [ "$peak" -gt "${stack_peak[$e]:-0}" ]; then stack_peak[$e]=$peak; stack_peak_run[$e]=$name; fi
}

# The firmware's log as the host's pulses and events CSV (log2csv.py).
to_csv() { python3 "$fw/log2csv.py" "$out/$1.log" "$out/$1.fw.pulses.csv" "$out/$1.fw.events.csv"; }
# The rows of a CSV (header kept) with t_us below $2.
before() { awk -F, -v t="$2" 'NR==1 || $1+0 < t' "$1"; }
npulses() { grep -c '^p,' "$1" || true; }
status_is() { [ "$rc" = "$2" ] && ok "$1: exit status $2" || fail "$1: exit status $rc, expected $2 (log: $out/$1.log)"; }

# 1. Golden patterns: firmware vs host, byte for byte.
for json in "$root"/tests/golden/supervise/*.json; do
  name=$(basename "$json" .json)
  limits="${json%.json}.limits.toml"
  enc=(); [ -f "$limits" ] && enc=(--limits "$limits")
  "$cli" pattern encode "$json" "${enc[@]}" --out "$out/$name.bin" >/dev/null
  "$cli" pattern supervise "$out/$name.bin" --out "$out/$name.host.pulses.csv" --events "$out/$name.host.events.csv" >/dev/null
  run_counted "$name" "$out/$name.bin" --knee
  status_is "$name" 0
  to_csv "$name"
  n=$(($(wc -l <"$out/$name.host.pulses.csv") - 1)); m=$(($(wc -l <"$out/$name.host.events.csv") - 1))
  if [ "$n" -gt 0 ] && cmp -s "$out/$name.host.pulses.csv" "$out/$name.fw.pulses.csv"; then
    ok "$name: $n pulses identical to the host's"
  else fail "$name: pulses differ from the host's ($out/$name.{host,fw}.pulses.csv)"; fi
  if cmp -s "$out/$name.host.events.csv" "$out/$name.fw.events.csv"; then
    ok "$name: $m events identical to the host's"
  else fail "$name: events differ from the host's ($out/$name.{host,fw}.events.csv)"; fi
  # The golden files are made with the pattern's limits file alone; the device plays
  # within the stricter of its own (surface) limits and those, so only the patterns
  # without a limits file are compared with them.
  if [ -f "$limits" ]; then
    echo "--   $name: golden file not compared (device limits: the stricter of the surface limits and $(basename "$limits"))"
  elif cmp -s "${json%.json}.pulses.csv" "$out/$name.fw.pulses.csv"; then
    ok "$name: pulses identical to the golden file"
  else fail "$name: pulses differ from ${json%.json}.pulses.csv"; fi
  # The f32 knee observer, bit for bit against the host's f32 (golden vectors written
  # by tests/tests/firmware_knee_f32.rs).
  knee="$root/tests/golden/firmware/$name.knee_f32.txt"
  grep '^k,' "$out/$name.log" >"$out/$name.fw.knee_f32.txt" || true
  k=$(wc -l <"$knee")
  if [ "$k" -gt 0 ] && cmp -s "$knee" "$out/$name.fw.knee_f32.txt"; then
    ok "$name: f32 knee observer identical to the host's ($k states, bits)"
  else fail "$name: f32 knee observer differs from $knee"; fi
  grep -q '^w,' "$out/$name.log" && fail "$name: the log lost lines" || true
done

# 2. Corrupted patterns: refused whole, status 2, no pulse.
good="$out/quadriceps_ramp_20hz.bin"
size=$(stat -c %s "$good")
refused() { # NAME EXPECTED-TEXT
  status_is "$1" 2
  local n; n=$(npulses "$out/$1.log")
  [ "$n" = 0 ] && ok "$1: no pulse emitted" || fail "$1: $n pulses emitted"
  grep -q "^x,pattern refused: .*$2" "$out/$1.log" && ok "$1: refused with '$2'" || fail "$1: no '$2' in $out/$1.log"
}
python3 - "$good" "$out" <<'PY'
import sys, zlib
src, out = sys.argv[1], sys.argv[2]
b = bytearray(open(src, 'rb').read())
c = bytearray(b); c[len(c) // 2] ^= 0x10                       # one flipped bit
open(out + '/bad_crc.bin', 'wb').write(c)
open(out + '/truncated.bin', 'wb').write(b[:len(b) - 7])         # cut short
open(out + '/too_short.bin', 'wb').write(b[:3])
v = bytearray(b[:-4]); v[0] = 3                                  # version 3, valid CRC
open(out + '/wrong_version.bin', 'wb').write(v + zlib.crc32(bytes(v)).to_bytes(4, 'little'))
t = bytearray(b[:-4]) + b'\x00'                                  # a trailing byte, valid CRC
open(out + '/trailing.bin', 'wb').write(t + zlib.crc32(bytes(t)).to_bytes(4, 'little'))
PY
run bad_crc "$out/bad_crc.bin"; refused bad_crc "bad CRC"
run truncated "$out/truncated.bin"; refused truncated "bad CRC"
run too_short "$out/too_short.bin"; refused too_short "too short"
run wrong_version "$out/wrong_version.bin"; refused wrong_version "version 3: this code reads version 2"
run trailing "$out/trailing.bin"; refused trailing "1 bytes after the payload"
# Limits violated: 120 mA against the device's 100 mA (encoded without limits, so the
# host's encoder does not refuse it; the device does).
"$cli" pattern encode "$fw/tests/over_limits.json" --out "$out/over_limits.bin" >/dev/null
run over_limits "$out/over_limits.bin"; refused over_limits "breaks the limits"

# 3. Faults while playing (the 5 s quadriceps ramp, 60 pulses on the host).
host="$out/quadriceps_ramp_20hz.host.pulses.csv"
fault_prefix() { # NAME CUT: pulses before CUT identical to the host's, none from CUT on
  to_csv "$1"
  before "$host" "$2" >"$out/$1.want.pulses.csv"
  local n; n=$(($(wc -l <"$out/$1.want.pulses.csv") - 1))
  cmp -s "$out/$1.want.pulses.csv" "$out/$1.fw.pulses.csv" \
    && ok "$1: the $n pulses before $2 µs identical to the host's, none after" \
    || fail "$1: pulses differ from the host's before $2 µs ($out/$1.{want,fw}.pulses.csv)"
}
# Watchdog: the host link falls silent at 1 s; the 1 s timeout trips at 2 s.
run watchdog "$good" --starve-at-us 1000000; to_csv watchdog
status_is watchdog 3
grep -q '^2000000,,watchdog_trip,1001000,0,1000000,us$' "$out/watchdog.fw.events.csv" && ok "watchdog: tripped at 2000000 µs after 1001000 µs of silence" || fail "watchdog: no trip event at 2 s"
grep -q '^z,2000000,watchdog$' "$out/watchdog.log" && ok "watchdog: outputs driven to zero at 2000000 µs" || fail "watchdog: outputs not driven to zero"
fault_prefix watchdog 2000000
# Emergency stop at 0.5 s; a re-arm at 0.8 s is refused: the stop latches.
run estop "$good" --estop-at-us 500000 --rearm-at-us 800000; to_csv estop
status_is estop 3
grep -q '^500000,,emergency_stop,0,0,0,$' "$out/estop.fw.events.csv" && ok "estop: stop recorded at 500000 µs" || fail "estop: no stop event"
grep -q '^z,500000,estop$' "$out/estop.log" && ok "estop: outputs driven to zero at 500000 µs" || fail "estop: outputs not driven to zero"
grep -q '^800000,,rearm_refused,0,0,0,$' "$out/estop.fw.events.csv" && ok "estop: re-arm at 800000 µs refused (latched)" || fail "estop: re-arm not refused"
grep -q '^s,emitted 10,outputs disabled$' "$out/estop.log" && ok "estop: still stopped at the end" || fail "estop: not latched to the end"
[ "$(grep -c '^z,' "$out/estop.log")" = 1 ] && ok "estop: outputs zeroed once, never re-enabled" || fail "estop: outputs zeroed more than once"
fault_prefix estop 500000
# Panic: the handler drives the outputs to zero and exits with 101.
run panic "$good" --panic-at-us 300000
status_is panic 101
grep -q '^z,,panic$' "$out/panic.log" && ok "panic: outputs driven to zero" || fail "panic: outputs not driven to zero"
fault_prefix panic 300000

# 4. Bad command lines and files: status 4, nothing played.
run no_file "$out/does-not-exist.bin"; status_is no_file 4
run bad_option "$good" --starve-at-us soon; status_is bad_option 4
for c in no_file bad_option; do [ "$(npulses "$out/$c.log")" = 0 ] && ok "$c: no pulse emitted" || fail "$c: pulses emitted"; done

# 5. Budgets: flash and RAM of every firmware ELF (the instruction budgets are checked
# by run_counted above).
for e in "${elves[@]}"; do
  b=$(basename "$e")
  read -r text data bss _ < <(size "$e" | awk 'NR==2')
  flash=$((text + data))
  [ "$flash" -le "$FLASH_BUDGET" ] && ok "$b: flash $flash B (text $text + data $data) within $FLASH_BUDGET B" \
    || fail "$b: flash $flash B (text $text + data $data) over its budget of $FLASH_BUDGET B"
  peak=${stack_peak[$e]:-}
  if [ -z "$peak" ]; then fail "$b: no run reported its stack peak (m,stack_peak_bytes)"; continue; fi
  ram=$((data + bss + peak))
  [ "$ram" -le "$RAM_BUDGET" ] && ok "$b: RAM $ram B (data $data + bss $bss + stack peak $peak, ${stack_peak_run[$e]}) within $RAM_BUDGET B" \
    || fail "$b: RAM $ram B (data $data + bss $bss + stack peak $peak, ${stack_peak_run[$e]}) over its budget of $RAM_BUDGET B"
done

echo "firmware-test: $passed passed, $failed failed"
[ "$failed" = 0 ]
