#!/usr/bin/env python3
"""Where the Cortex-M4 firmware's instructions go, per function and per step.

Runs a firmware image under QEMU with an execution trace (`-d
exec,nochain,in_asm`), counts every executed translation block's guest
instructions against the function QEMU names for it, and divides by the
number of steps traced, taken from the calls of a function with a known
count per step. The trace grows by about 60 MB per second of emulation.

    (cd firmware && cargo build --release)
    python3 benches/m4-trace/profile.py firmware/target/thumbv7em-none-eabihf/release/agent-int8 \
        --seconds 20 --per-step gather_table=360

`gather_table=360`: the int8 image gathers 360 patches per step (144 + 36
positions in each of the two networks); for the f32 image give any
function with a known count, or leave it out to get totals. The startup
(building the agent, painting the stack) lands in `cb_firmware::run`.

Code the compiler inlined counts against the function it was inlined into.
`--inline` counts every instruction against the innermost function of its
address instead (the source function, through `llvm-addr2line -i`), which
needs line tables in the image:

    (cd firmware && CARGO_PROFILE_RELEASE_DEBUG=line-tables-only cargo build --release)
    python3 benches/m4-trace/profile.py firmware/target/thumbv7em-none-eabihf/release/demo-compressor-int8 \
        --seconds 20 --inline
"""
import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile

TRACE = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")


def profile(log, first=None):
    """Per-function and per-address instruction counts of a trace, counting
    executions only from the first run of the block at address `first` (all
    of them when it is None)."""
    blocks = {}  # start pc -> the block's instruction addresses
    names = {}
    runs = collections.Counter()
    start = None
    counting = first is None
    with open(log, errors="replace") as f:
        for line in f:
            if line.startswith("Trace"):
                m = TRACE.match(line)
                if m:
                    pc = int(m.group(1), 16)
                    name = line.rsplit("]", 1)[1].strip()
                    counting = counting or pc == first
                    if counting:
                        runs[pc] += 1
                    names.setdefault(pc, name)
            elif line.startswith("0x"):
                pc = int(line[:10], 16)
                if start is None:
                    start = pc
                    blocks[start] = []
                blocks[start].append(pc)
            elif line.startswith("---") or line.startswith("IN:"):
                start = None
    per_fn = collections.Counter()
    per_pc = collections.Counter()
    for pc, n in runs.items():
        pcs = blocks.get(pc, [])
        per_fn[names.get(pc, "?")] += n * len(pcs)
        for i in pcs:
            per_pc[i] += n
    return per_fn, runs, per_pc


def innermost(elf, per_pc):
    """Instructions per innermost (inlined) source function."""
    addrs = sorted(per_pc)
    out = subprocess.run(["llvm-addr2line", "-a", "-f", "-i", "-C", "-e", elf],
                         input="\n".join(hex(a) for a in addrs), capture_output=True,
                         text=True, check=True).stdout.splitlines()
    fn_of = {}
    cur = None
    for line in out:
        if line.startswith("0x"):
            cur = int(line, 16)
        elif cur is not None and cur not in fn_of:
            fn_of[cur] = line.strip()
    per_fn = collections.Counter()
    for a, n in per_pc.items():
        per_fn[fn_of.get(a, "?")] += n
    return per_fn


def symbol(elf, part):
    out = subprocess.run(["llvm-nm", "-C", elf], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        fields = line.split(None, 2)
        if len(fields) == 3 and part in fields[2]:
            return int(fields[0], 16) & ~1
    sys.exit(f"no symbol containing {part!r} in {elf}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("elf")
    ap.add_argument("--seconds", type=float, default=20.0, help="emulation time to trace")
    ap.add_argument("--per-step", help="NAME=COUNT: a function called COUNT times per step")
    ap.add_argument("--top", type=int, default=16)
    ap.add_argument("--from", dest="first", metavar="NAME",
                    help="count only from the first run of a function whose name contains NAME "
                         "(leaves the startup out)")
    ap.add_argument("--inline", action="store_true",
                    help="count inlined code against its own function (needs line tables)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as work:
        log = os.path.join(work, "trace.log")
        cmd = ["timeout", str(a.seconds), "qemu-system-arm", "-cpu", "cortex-m4", "-machine",
               "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none", "-icount",
               "shift=0", "-semihosting-config", "enable=on,target=native", "-kernel",
               os.path.abspath(a.elf), "-d", "exec,nochain,in_asm", "-D", log]
        subprocess.run(cmd, cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        first = symbol(a.elf, a.first) if a.first else None
        per_fn, runs, per_pc = profile(log, first)
    if a.inline:
        per_fn = innermost(a.elf, per_pc)
    steps = 1.0
    if a.per_step:
        name, count = a.per_step.split("=")
        steps = runs[symbol(a.elf, name)] / float(count)
        if steps == 0:
            sys.exit(f"{name} never ran: the trace ended in the startup; raise --seconds")
        print(f"steps traced: {steps:.1f}")
    total = sum(per_fn.values())
    print(f"instructions traced: {total}" + (", per step:" if a.per_step else ":"))
    top = per_fn.most_common(a.top)
    plain = subprocess.run(["llvm-cxxfilt"], input="\n".join(fn for fn, _ in top),
                           capture_output=True, text=True).stdout.split("\n")
    for (fn, n), name in zip(top, plain):
        print(f"{n / steps:12.0f} {100 * n / total:5.1f}%  {name or fn}")


if __name__ == "__main__":
    main()
