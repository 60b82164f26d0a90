#!/usr/bin/env python3
"""The firmware's semihosting log as the host's CSV files.

Usage: log2csv.py LOG PULSES.csv EVENTS.csv

`p` lines become the rows of `myostim pattern supervise --out` (t_us, channel,
phase_width_us, interphase_gap_us, amplitude_mA, charge_nC: integers, and mA and nC as
exact decimals with 3 digits), after checking that each pulse is charge-balanced (the
second phase mirrors the first). `e` lines become the rows of `--events`, the three
values raw as the supervisor recorded them (`uN` a whole number, `sN` a signed one, `mN`
thousandths, `xH` the 16 hex digits of an f64's bits), turned into the f64 the host
computes (`Raw::to_f64` in the core: n as f64, or n as f64 / 1000.0, both correctly
rounded in Python as in Rust) and printed as Rust's `{}` prints an f64: the shortest
decimal that reads back to the same bits, never in exponent form, no ".0" for whole
numbers. Exits 1 on a malformed or unbalanced line, naming it.
"""
import decimal
import struct
import sys

PULSES_HEADER = "t_us,channel,phase_width_us,interphase_gap_us,amplitude_mA,charge_nC"
EVENTS_HEADER = "t_us,channel,event,requested,applied,limit,unit"


def raw_f64(raw: str) -> float:
    """An event's raw value (`uN`, `sN`, `mN` or `xH`) as the f64 the host computes."""
    tag, text = raw[0], raw[1:]
    if tag == "x" and len(text) == 16:
        return struct.unpack(">d", bytes.fromhex(text))[0]
    n = int(text)
    if tag == "u" and n >= 0:
        return float(n)
    if tag == "s":
        return float(n)
    if tag == "m" and n >= 0:
        return float(n) / 1000.0
    raise ValueError(raw)


def rust_f64(raw: str) -> str:
    """An event's raw value as Rust's Display prints its f64."""
    x = raw_f64(raw)
    if x != x:
        return "NaN"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    # repr is the shortest round-trip decimal; write it out without an exponent.
    text = format(decimal.Decimal(repr(x)), "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def milli(n: int) -> str:
    return f"{n // 1000}.{n % 1000:03d}"


def main() -> int:
    log, pulses_path, events_path = sys.argv[1:4]
    pulses, events = [PULSES_HEADER], [EVENTS_HEADER]
    with open(log, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            fields = line.rstrip("\n").split(",")
            try:
                if fields[0] == "p":
                    t, ch, w1, a1, gap, w2, a2 = (int(v) for v in fields[1:8])
                    if (w1, a1) != (w2, a2):
                        print(f"{log}:{number}: unbalanced pulse: {line.strip()}", file=sys.stderr)
                        return 1
                    pulses.append(f"{t},{ch},{w1},{gap},{milli(a1)},{milli(a1 * w1)}")
                elif fields[0] == "e":
                    t, ch, name, req, app, lim, unit = fields[1:8]
                    events.append(
                        f"{int(t)},{ch},{name},{rust_f64(req)},{rust_f64(app)},{rust_f64(lim)},{unit}"
                    )
            except (ValueError, IndexError):
                print(f"{log}:{number}: malformed line: {line.strip()}", file=sys.stderr)
                return 1
    for path, rows in ((pulses_path, pulses), (events_path, events)):
        with open(path, "w", encoding="utf-8") as out:
            out.write("\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
