#!/usr/bin/env bash
# vo-cnn's AMX tile unit (crates/vo-cnn/src/kernels/x86_64/amx/mod.rs) against its tile model
# (kernels/generic/tmul.rs), both compiled from the crate's own files, run bare metal in the
# Bochs emulator's Sapphire Rapids CPU (AMX-TILE, AMX-BF16): for a CPU without AMX, the one
# way to run the tile instructions. Bochs emulates no XFD, so Linux will not hand it the tile
# state: boot.S goes from the boot sector to long mode, sets XCR0 with the tile state itself,
# and calls payload.rs, which prints over port 0xe9 how many outputs of 40 random tile products
# (1-3 steps summed, A read at strides of 16-40 pairs) the two give bit for bit, then the same
# for the whole tiled GEMM (kernels/bf16/tiled, the encoder's bf16-amx path) on each unit.
#
#   tools/check/amx_bochs/run.sh BOCHS
#
# BOCHS: a Bochs 3.0 binary configured with --enable-x86-64 --enable-avx --enable-evex
# --enable-amx --with-nogui (Debian's 2.7 has no AMX; Bochs's git has, and its BIOS
# bios/BIOS-bochs-latest beside the binary is used; VGABIOS, default Debian's vgabios package's
# /usr/share/bochs/VGABIOS-lgpl-latest, is the VGA ROM Bochs insists on). What it checks is the instructions,
# the tile configuration and the operands, against Bochs's model of TDPBF16PS, which the
# tile model follows; whether real AMX sums that way is tools/check/amx.sh's question.
set -euo pipefail
bochs=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
src=$here/../../../crates/vo-cnn/src/kernels
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
mkdir -p "$work/gen"
# include! takes items only: the files as they are, their inner doc comments dropped (and
# tiled's `mod unit;`, which payload.rs includes in place).
for f in bf16/operands.rs bf16/tiled/unit.rs bf16/tiled/mod.rs generic/tmul.rs x86_64/amx/mod.rs; do
  sed -e '/^\/\/!/d' -e '/^mod unit;$/d' "$src/$f" >"$work/gen/$(echo "$f" | tr / _)"
done
cp "$here/payload.rs" "$here/boot.S" "$here/link.ld" "$here/mem.c" "$work/"
cd "$work"
rustc --edition 2024 --crate-type staticlib -C panic=abort -C opt-level=2 -C relocation-model=static \
  -C target-cpu=x86-64 payload.rs -o libpayload.a
gcc -ffreestanding -fno-builtin -fno-tree-loop-distribute-patterns -fno-pic -fno-pie -mno-red-zone \
  -fno-stack-protector -O2 -c mem.c -o mem.o
as boot.S -o boot.o --defsym SECTORS=64
ld -T link.ld -o boot.elf boot.o mem.o --gc-sections libpayload.a 2>/dev/null
objcopy -O binary boot.elf boot.bin
[ "$(stat -c %s boot.bin)" -le $((65 * 512)) ] || { echo "payload past the 64 sectors boot.S reads"; exit 1; }
truncate -s $((20 * 16 * 63 * 512)) disk.img
dd if=boot.bin of=disk.img conv=notrunc status=none
cat >bochsrc <<RC
megs: 32
cpu: model=sapphire_rapids, count=1, ips=100000000
romimage: file=$(dirname "$bochs")/bios/BIOS-bochs-latest
vgaromimage: file=${VGABIOS:-/usr/share/bochs/VGABIOS-lgpl-latest}
ata0-master: type=disk, path=$work/disk.img, mode=flat, cylinders=20, heads=16, spt=63
boot: disk
display_library: nogui
port_e9_hack: enabled=1
log: $work/bochs.log
clock: sync=none
RC
timeout 300 "$bochs" -q -f bochsrc >run.out 2>&1 || true
grep -a "vo-cnn" run.out || { echo "no result; the end of Bochs's log:"; tail -20 bochs.log; exit 1; }
[ "$(grep -a -c "trials with a difference: 0$" run.out)" = 2 ]
