#!/usr/bin/env python3
"""The instructions a tick executes on the emulated Cortex-M7, by mnemonic, from QEMU's log.

Run the `controller` binary on a short replay with every translated block and every execution
of one logged (no -icount):

    qemu-system-arm -M mps2-an500 -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native,arg=controller,arg=DIR,arg=LAW \
      -d in_asm,exec,nochain -D log.txt -kernel target/thumbv7em-none-eabihf/release/controller
    python3 instruction_mix.py log.txt

A tick is everything executed from the entry of `flebot_firmware::law::Control::tick` until
execution is back in the function that called it (the log's `IN:` blocks give each block's
instructions; `-d nochain` logs every execution of a block as a `Trace` line). It prints per
tick the number of instructions (an independent check of the `-icount` counts, which count
the same blocks) and, over all ticks, the mnemonics, with the double-precision ones apart.
"""

import collections
import re
import sys

TICK = "law7Control4tick"  # the mangled name's part (legacy and v0 manglings both contain it)


def main(path):
    blocks = {}  # start address -> list of mnemonics (latest translation)
    current = None
    ticks = []  # per tick: Counter of mnemonics
    in_tick, caller, last_symbol = False, None, None
    with open(path, errors="replace") as f:
        for line in f:
            if line.startswith("IN:"):
                current = []
                continue
            if current is not None:
                m = re.match(r"0x([0-9a-f]+):\s+(?:[0-9a-f]{4}\s+){1,2}\s*(\S+)", line)
                if m:
                    if not current:
                        blocks[int(m.group(1), 16)] = current
                    current.append(m.group(2))
                    continue
                current = None
            if line.startswith("Trace"):
                m = re.match(r"Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/[^\]]*\] ?(.*)", line)
                if not m:
                    continue
                pc, symbol = int(m.group(1), 16), m.group(2).strip()
                if not in_tick and TICK in symbol:
                    in_tick, caller = True, last_symbol
                    ticks.append(collections.Counter())
                elif in_tick and symbol == caller:
                    in_tick = False
                if in_tick:
                    for mnemonic in blocks.get(pc, ()):
                        ticks[-1][mnemonic] += 1
                last_symbol = symbol
    if not ticks:
        sys.exit(f"{path}: no tick found (no block of a function named like *{TICK}*)")
    total = collections.Counter()
    for t in ticks:
        total.update(t)
    counts = [sum(t.values()) for t in ticks]
    print(f"{path}: {len(ticks)} ticks; instructions per tick: {counts}")
    n = sum(total.values())
    f64 = {k: v for k, v in total.items() if ".f64" in k}
    print(f"per tick on average: {n / len(ticks):.0f} instructions, of which double-precision "
          f"VFP {sum(f64.values()) / len(ticks):.0f}:")
    print("  " + ", ".join(f"{k} {v / len(ticks):.0f}" for k, v in
                           sorted(f64.items(), key=lambda kv: -kv[1])))
    rest = sorted(((k, v) for k, v in total.items() if ".f64" not in k), key=lambda kv: -kv[1])
    print("  others: " + ", ".join(f"{k} {v / len(ticks):.0f}" for k, v in rest[:16]))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: instruction_mix.py QEMU_LOG")
    main(sys.argv[1])
