#!/usr/bin/env bash
# Exact guest instruction counts of the firmware's measured regions under QEMU, with the
# project's TCG plugin tools/qemu-insncount (built by its build.sh when missing).
#
# Usage:
#   insncount.sh ELF [FIRMWARE ARGS...]    runs ELF (semihosting arguments: FIRMWARE ARGS)
#                                          and prints the summary below
#   insncount.sh --plugin ELF              prints the -plugin option value (the plugin and
#                                          ELF's marker addresses) for a run of one's own
#   insncount.sh --summary ELF STDERR      the summary of such a run, from its stderr file
#
# The summary has one line per kind of measured region whose marker functions ELF has,
#   tick: regions=N min=A mean=B max=C        marker_begin .. marker_end, around every
#                                             Stimulator::tick (supervisor + scheduler +
#                                             pattern player)
#   knee_step: regions=N min=A mean=B max=C   marker_knee_begin .. marker_knee_end, around
#                                             every fixed step of the f32 knee model
# (instructions per region; the marker call itself, 3 instructions, is counted in each),
# then total_insns=T, the whole run. It fails when the run's stderr has no total (the
# plugin did not load, or QEMU did not exit normally) or a region is left open.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# Region kinds: NAME BEGIN-SYMBOL END-SYMBOL.
regions=("tick marker_begin marker_end" "knee_step marker_knee_begin marker_knee_end")

nm_bin=$(ls "$(rustc --print sysroot 2>/dev/null)"/lib/rustlib/*/bin/llvm-nm 2>/dev/null | head -n1 || true)
[ -n "$nm_bin" ] || nm_bin=nm
command -v "$nm_bin" >/dev/null || { echo "insncount.sh: no nm (apt-get install binutils)" >&2; exit 1; }

# "ADDRESS SYMBOL" for each marker of ELF (address with the Thumb bit cleared, 0x%08x).
markers() {
  local elf=$1 r k b e ab ae
  for r in "${regions[@]}"; do
    read -r k b e <<<"$r"
    ab=$("$nm_bin" "$elf" | awk -v s="$b" '$3==s{print "0x"$1}')
    ae=$("$nm_bin" "$elf" | awk -v s="$e" '$3==s{print "0x"$1}')
    if [ -z "$ab" ] && [ -z "$ae" ]; then continue; fi
    if [ -z "$ab" ] || [ -z "$ae" ]; then echo "insncount.sh: $elf has only one of $b and $e" >&2; exit 1; fi
    printf '0x%08x %s\n0x%08x %s\n' $((ab & ~1)) "$b" $((ae & ~1)) "$e"
  done
}

plugin() {
  local so m; so=$("$here/../tools/qemu-insncount/build.sh")
  m=$(markers "$1")
  printf '%s' "$so"
  [ -z "$m" ] || printf ',mark=%s' $(awk '{print $1}' <<<"$m")
  echo
}

summary() {
  local elf=$1 err=$2 m map=""
  m=$(markers "$elf")
  for r in "${regions[@]}"; do map="$map $r"; done
  awk -v regions="$map" -v marks="$m" '
    BEGIN {
      n = split(regions, w, " ")
      for (i = 1; i + 2 <= n; i += 3) { kind_of_begin[w[i + 1]] = w[i]; kind_of_end[w[i + 2]] = w[i]; order[++nk] = w[i] }
      n = split(marks, w, /[ \n]/)
      for (i = 1; i + 1 <= n; i += 2) sym[w[i]] = w[i + 1]
    }
    /^insncount: pc=.* reached at insn / {
      pc = $2; sub("pc=", "", pc); s = sym[pc]; c = $NF
      if (s in kind_of_begin) { k = kind_of_begin[s]; if (k in open) bad = bad " " k " begun twice"; open[k] = c }
      else if (s in kind_of_end) {
        k = kind_of_end[s]
        if (!(k in open)) { bad = bad " " k " ended before it began"; next }
        v = c - open[k]; delete open[k]
        cnt[k]++; sum[k] += v
        if (!(k in mx) || v > mx[k]) mx[k] = v
        if (!(k in mn) || v < mn[k]) mn[k] = v
      }
    }
    /^insncount: total / { total = $3 }
    END {
      for (i = 1; i <= nk; i++) { k = order[i]
        if (k in cnt) printf "%s: regions=%d min=%d mean=%.1f max=%d\n", k, cnt[k], mn[k], sum[k] / cnt[k], mx[k] }
      for (k in open) bad = bad " " k " left open"
      if (total == "") { print "insncount.sh: no total in the run'"'"'s stderr (the plugin did not load or QEMU did not exit)" > "/dev/stderr"; exit 1 }
      if (bad != "") { print "insncount.sh:" bad > "/dev/stderr"; exit 1 }
      print "total_insns=" total
    }' "$err"
}

case ${1:-} in
  --plugin) [ $# = 2 ] || { echo "usage: insncount.sh --plugin ELF" >&2; exit 2; }; plugin "$2" ;;
  --summary) [ $# = 3 ] || { echo "usage: insncount.sh --summary ELF STDERR" >&2; exit 2; }; summary "$2" "$3" ;;
  ""|-*) echo "usage: insncount.sh ELF [FIRMWARE ARGS...] | --plugin ELF | --summary ELF STDERR" >&2; exit 2 ;;
  *)
    elf=$1; shift
    semi="enable=on,target=native,arg=myostim-fw"
    for a in "$@"; do semi="$semi,arg=$a"; done
    err=$(mktemp); trap 'rm -f "$err"' EXIT
    # QEMU's own status is the firmware's (semihosting exit): not an error here.
    qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic -semihosting-config "$semi" \
      -plugin "$(plugin "$elf")" -kernel "$elf" 2>"$err" >/dev/null || true
    summary "$elf" "$err"
    ;;
esac
