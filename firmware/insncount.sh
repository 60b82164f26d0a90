#!/usr/bin/env bash
# Exact guest instruction counts of the firmware's measured regions under QEMU, with the
# TCG plugin of ../shared/tools/qemu-insncount (built by its build.sh; needs gcc).
#
# Usage: insncount.sh ELF [FIRMWARE ARGS...]
#   Runs ELF (semihosting arguments: FIRMWARE ARGS) and prints, for each pair of marker
#   functions (marker_begin/marker_end around every tick of the stimulator, i.e.
#   supervisor + scheduler + pattern player; marker_knee_begin/marker_knee_end around
#   every fixed step of the f32 knee model), the number of regions and the minimum, mean
#   and maximum instructions per region (the marker call itself, 3 instructions, is
#   counted in each).
set -euo pipefail
elf=$1; shift
here=$(cd "$(dirname "$0")" && pwd)
tools=${MYOSTIM_INSNCOUNT_DIR:-$here/../../shared/tools/qemu-insncount}
so=$("$tools/build.sh")
nm_bin=$(ls "$(rustc --print sysroot)"/lib/rustlib/*/bin/llvm-nm 2>/dev/null | head -n1 || true)
[ -n "$nm_bin" ] || nm_bin=nm
addr() { "$nm_bin" "$elf" | awk -v s="$1" '$3==s{print "0x"$1}'; }
marks=(marker_begin marker_end marker_knee_begin marker_knee_end)
plugin="$so"; declare -A name
for m in "${marks[@]}"; do
  a=$(addr "$m"); [ -n "$a" ] || { echo "no symbol $m in $elf" >&2; exit 1; }
  plugin="$plugin,arg=$a"; name[$((a & ~1))]=$m
done
semi="enable=on,target=native,arg=myostim-fw"
for a in "$@"; do semi="$semi,arg=$a"; done
log=$(mktemp)
qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic -semihosting-config "$semi" \
  -plugin "$plugin" -kernel "$elf" 2>"$log" >/dev/null || true
map=""; for k in "${!name[@]}"; do map="$map $(printf '0x%08x' "$k")=${name[$k]}"; done
awk -v map="$map" '
  BEGIN { n = split(map, kv, " "); for (i = 1; i <= n; i++) { split(kv[i], p, "="); nm[p[1]] = p[2] } }
  /reached at insn/ { pc = $2; sub("pc=", "", pc); m = nm[pc]; c = $NF
    if (m == "marker_begin") b = c
    else if (m == "marker_end") add("tick", c - b)
    else if (m == "marker_knee_begin") kb = c
    else if (m == "marker_knee_end") add("knee_step", c - kb) }
  /total/ { total = $3 }
  function add(k, v) { cnt[k]++; sum[k] += v; if (!(k in mx) || v > mx[k]) mx[k] = v; if (!(k in mn) || v < mn[k]) mn[k] = v }
  END { for (k in cnt) printf "%s: regions=%d min=%d mean=%.1f max=%d\n", k, cnt[k], mn[k], sum[k] / cnt[k], mx[k]
        print "total_insns=" total }' "$log"
rm -f "$log"
