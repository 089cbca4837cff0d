#!/usr/bin/env bash
# The firmware's CI step (`.ci/run` runs it; README "On a microcontroller"): FLEBOT II's
# generated controller built for the Cortex-M7 (thumbv7em-none-eabihf, target-cpu=cortex-m7)
# and for the host in one cargo run, then under QEMU's mps2-an500:
#   1. the closed loop, controller and plant on the emulated processor, both laws, trial 1;
#   2. the controller of both laws alone, replaying the host's recording of trial 1, under
#      -icount (instruction counts);
#   3. the paper's law alone, linked into 64 KiB of flash and 16 KiB of RAM, replaying it too.
# Every command of the emulator must equal the host's (the same code on the libm path) to
# 1e-12 V, each law's longest tick must take at most 10 % of Ts at 480 MHz by the instruction
# count, and the budget binary must link no soft-float double-precision routine; anything else
# exits non-zero.
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v qemu-system-arm >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    qemu-system-arm >/dev/null
fi
qemu-system-arm --version | head -1
rustup target add thumbv7em-none-eabihf
rustup component add llvm-tools
host=$(rustc -vV | sed -n 's/^host: //p')
tools=$(rustc --print sysroot)/lib/rustlib/$host/bin
cargo build --release --locked --target thumbv7em-none-eabihf --target "$host"
run=target/$host/release/closed-loop
mcu=target/thumbv7em-none-eabihf/release
out=target/ci
mkdir -p $out

"$tools/llvm-size" $mcu/closed-loop $mcu/controller $mcu/paper-tick
# Double precision in hardware: the budget binary calls no soft-float helper (__aeabi_d*); in
# the others the only callers are core's float formatting (core comes precompiled for the
# target's generic, single-precision FPU), which no tick reaches.
if "$tools/llvm-nm" $mcu/paper-tick | grep -q ' __aeabi_d'; then
  echo "paper-tick links soft-float double-precision routines"
  exit 1
fi
for elf in $mcu/closed-loop $mcu/controller; do
  callers=$("$tools/llvm-objdump" -d --mcpu=cortex-m7 "$elf" |
    awk '/^[0-9a-f]+ <.*>:$/ {f = $2} /\tbl\t.*<__aeabi_d/ {print f}' | sort -u |
    grep -v '4core3fmt5float' || true)
  if [[ -n $callers ]]; then
    echo "$elf: soft-float double-precision calls from: $callers"
    exit 1
  fi
done

# 1. The closed loop on the microcontroller against the same loop on the host.
$run --record $out/replay >$out/host.txt
./qemu.sh $mcu/closed-loop >$out/closed-loop.txt
grep '^summary' $out/closed-loop.txt
$run --check $out/closed-loop.txt
# 2. Both laws' controller alone, counted.
QEMU_ICOUNT=7 ./qemu.sh $mcu/controller $out/replay paper full >$out/controller.txt
$run --check $out/controller.txt
$run --cost $out/controller.txt --max-share 10
# 3. The paper's law in its budget.
QEMU_ICOUNT=7 ./qemu.sh $mcu/paper-tick $out/replay paper >$out/paper-tick.txt
$run --law paper --check $out/paper-tick.txt
$run --cost $out/paper-tick.txt --max-share 10
