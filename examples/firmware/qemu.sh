#!/usr/bin/env bash
# Runs a firmware ELF under QEMU's mps2-an500 (Cortex-M7), with semihosting for its output,
# its files and its arguments: qemu.sh ELF [ARG...]. QEMU_ICOUNT=S adds `-icount shift=S`
# (every instruction 2^S ns of virtual time: what the instruction counts are read from).
set -euo pipefail
elf=$1
shift
config="enable=on,target=native,arg=$(basename "$elf")"
for a in "$@"; do
  config+=",arg=$a"
done
icount=()
if [[ -n "${QEMU_ICOUNT:-}" ]]; then
  icount=(-icount "shift=$QEMU_ICOUNT,align=off,sleep=off")
fi
exec qemu-system-arm -M mps2-an500 -nographic -monitor none -serial none \
  "${icount[@]}" -semihosting-config "$config" -kernel "$elf"
