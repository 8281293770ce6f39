#!/usr/bin/env python3
"""Where the firmware's instructions go, by function, from QEMU's logs.

Run the firmware with `-d in_asm,exec,nochain -D qemu.log` (every
translated block's instructions once, then every block executed, chaining
off so that each execution is logged), then `profile.py qemu.log`. Prints
the instructions executed per function, the one-off part (the in-place
check of the grid, start-up, printing), and the instructions spent in the
soft-float f64 routines of compiler_builtins with the function that called
them: a Cortex-M4F has an FPU for f32 only.

The README's "On a microcontroller" gives the commands (a few hundred rays:
the log holds a line per block executed).
"""
import collections
import re
import sys

SOFT_F64 = re.compile(r"^(__aeabi_(d|f2d|ui2d|ul2d|l2d|i2d)|_RNv.*compiler_builtins5float)")
ONE_OFF = re.compile(
    r"check_primitives|check_voxel_lists|check_nested_lists|5bytes6tables|4hash9VoxelHash8borrowed"
    r"|__aeabi_mem|memcpy|Reset|DefaultPreInit|fmt|semihosting|flt2dec"
)
CALIBRATE = re.compile(r"9calibrate")


def main(path):
    length, symbol, executed = {}, {}, []
    block, name = None, None
    for line in open(path, errors="replace"):
        if line.startswith("IN:"):
            name, block = line[3:].strip(), None
            continue
        m = re.match(r"0x([0-9a-f]{8}):\s", line)
        if m and name is not None:
            if block is None:
                block = int(m.group(1), 16)
                length[block], symbol[block] = 0, name
            length[block] += 1
            continue
        if line.startswith("Trace"):
            m = re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line)
            executed.append(int(m.group(1), 16))
            name = None

    per_function = collections.Counter()
    soft_by_caller = collections.Counter()
    caller = "?"
    for b in executed:
        s, n = symbol.get(b, "?"), length.get(b, 0)
        per_function[s] += n
        if SOFT_F64.match(s):
            soft_by_caller[caller] += n
        else:
            caller = s
    total = sum(per_function.values())
    one_off = sum(n for s, n in per_function.items() if ONE_OFF.search(s))
    calibration = sum(n for s, n in per_function.items() if CALIBRATE.search(s))
    rest = total - one_off - calibration
    soft = sum(soft_by_caller.values())
    print(f"instructions {total}: one-off {one_off}, calibration loop {calibration}, the rays {rest}")
    for s, n in per_function.most_common(25):
        print(f"{n:>11} {100 * n / total:5.1f}%  {s[:100]}")
    print(f"soft-float f64 {soft} ({100 * soft / max(1, rest):.1f}% of the rays'), called from:")
    for s, n in soft_by_caller.most_common(8):
        print(f"{n:>11}  {s[:100]}")


if __name__ == "__main__":
    main(sys.argv[1])
