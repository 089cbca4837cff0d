#!/usr/bin/env bash
# Runs a firmware ELF under QEMU's mps2-an500 (Cortex-M7), with semihosting for its output,
# its files and its arguments: qemu.sh ELF [ARG...]. QEMU_ICOUNT=S adds `-icount shift=S`
# (every instruction 2^S ns of virtual time: what the instruction counts are read from). A
# firmware that faults spins in its HardFault handler: QEMU_TIMEOUT (default 300 s) ends it.
set -euo pipefail
elf=$1
shift
config="enable=on,target=native,arg=$(basename "$elf")"
for a in "$@"; do
  if [[ $a == *,* ]]; then
    echo "qemu.sh: an argument with a comma cannot pass through -semihosting-config: $a" >&2
    exit 2
  fi
  config+=",arg=$a"
done
icount=()
if [[ -n "${QEMU_ICOUNT:-}" ]]; then
  icount=(-icount "shift=$QEMU_ICOUNT,align=off,sleep=off")
fi
exec timeout "${QEMU_TIMEOUT:-300}" qemu-system-arm -M mps2-an500 -nographic -monitor none \
  -serial none "${icount[@]}" -semihosting-config "$config" -kernel "$elf"
