"""stack_depth - worst-case stack depth of an ARM image, from the compiler's -fstack-usage
output and a call graph read from the linked image's disassembly.

Frames: the .su files (gcc -fstack-usage) give each function's frame; a function without one
(newlib, hand-written assembly) gets the frame its prologue pushes (push/stmdb, vpush, sub sp),
read from the disassembly, and is listed as such. A "dynamic" frame (alloca, variable-length
arrays) is refused, since no bound can be given.

Calls: every bl/blx <label> and every b/b.w to the start of another function (tail call) is an
edge. Indirect calls (blx rN, bx rN other than a return) cannot be resolved from the code:
each function containing one must be given its possible targets with --indirect
caller=target[,target...] (or caller=none when the pointer is never set in the image);
an unlisted one is an error, so that no call is silently left out.
Recursion is an error.

Worst case: the deepest path from Reset_Handler (main), plus each interrupt handler's deepest
path and its exception frame (104 bytes with the lazily stacked FPU context), summed over all
handlers because handlers of different priorities can nest, plus the fault handler's path
and frame (a fault can preempt any of them). Exit status 1 when that exceeds --stack-bytes.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

EXC_FRAME = 104
FUNC_RE = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
INSN_RE = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
CALL_RE = re.compile(r"^(bl|blx)$")
BR_RE = re.compile(r"^b(\.w|\.n)?$|^b(eq|ne|cs|cc|mi|pl|hi|ls|ge|lt|gt|le|hs|lo)(\.w|\.n)?$")
TARGET_RE = re.compile(r"^([0-9a-f]+) <([^>+]+)>")


def _norm(name: str) -> str:
    """GCC's clone names differ between the .su file (axis_coef.constprop) and the symbol
    table (axis_coef.constprop.0): compare without the clone numbers."""
    return re.sub(r"\.\d+", "", name)


def read_su(files: list[Path]) -> dict[str, tuple[int, str]]:
    frames: dict[str, tuple[int, str]] = {}
    for su in files:
        if True:
            for line in su.read_text().splitlines():
                parts = line.split("\t")
                if len(parts) != 3:
                    continue
                name = _norm(parts[0].rsplit(":", 1)[-1])
                n, kind = int(parts[1]), parts[2]
                old = frames.get(name)
                if old is None or n > old[0]:  # same static name in two files: the larger
                    frames[name] = (n, kind)
    return frames


def disassemble(elf: Path, objdump: str) -> dict[str, dict]:
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    funcs: dict[str, dict] = {}
    starts: dict[int, str] = {}
    cur = None
    for line in out.splitlines():
        m = FUNC_RE.match(line)
        if m:
            cur = {"addr": int(m.group(1), 16), "insns": []}
            funcs[m.group(2)] = cur
            starts[cur["addr"]] = m.group(2)
            continue
        m = INSN_RE.match(line)
        if m and cur is not None:
            cur["insns"].append((m.group(2), m.group(3)))
    for name, f in funcs.items():
        calls, indirect, push = set(), False, 0
        for i, (op, args) in enumerate(f["insns"]):
            t = TARGET_RE.match(args)
            if CALL_RE.match(op) and t:
                calls.add(t.group(2))
            elif CALL_RE.match(op) or (op == "bx" and args.strip() != "lr"):
                indirect = True
            elif BR_RE.match(op) and t and int(t.group(1), 16) in starts and t.group(2) != name:
                calls.add(t.group(2))
            if i < 12:  # prologue of a function without a .su entry
                if op in ("push", "stmdb", "push.w", "vpush") and "sp" in args or op in ("push", "vpush", "push.w"):
                    regs = re.search(r"\{([^}]*)\}", args)
                    if regs:
                        n = 0
                        for r in regs.group(1).split(","):
                            r = r.strip()
                            if "-" in r:
                                a, b = r.split("-")
                                n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
                            elif r:
                                n += 1
                        push += 4 * n * (2 if op == "vpush" and "d" in regs.group(1) else 1)
                elif op in ("sub", "sub.w", "subw") and args.startswith("sp, sp, #"):
                    push += int(args.split("#")[1].split()[0], 0)
        f["calls"], f["indirect"], f["prologue"] = calls, indirect, push
    return funcs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="stack_depth", description=__doc__.splitlines()[0])
    ap.add_argument("--elf", required=True, type=Path)
    ap.add_argument("--su", action="append", default=[], type=Path, help=".su file of a linked object")
    ap.add_argument("--su-dir", action="append", default=[], type=Path, help="every .su file below")
    ap.add_argument("--stack-bytes", type=int, required=True)
    ap.add_argument("--indirect", action="append", default=[], help="caller=target[,target]")
    ap.add_argument("--isr", action="append", default=["board_timer_irq", "board_usart_irq"])
    ap.add_argument("--fault", default="board_fault")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args(argv)

    su_files = list(a.su) + [p for d in a.su_dir for p in sorted(d.rglob("*.su"))]
    missing = [str(p) for p in su_files if not p.is_file()]
    if not su_files or missing:
        print(f"stack_depth: no .su files, or missing: {missing[:3]}", file=sys.stderr)
        return 2
    frames = read_su(su_files)
    funcs = disassemble(a.elf, a.objdump)
    indirect: dict[str, set[str]] = {}
    for spec in a.indirect:
        caller, _, targets = spec.partition("=")
        if not targets:
            print(f"stack_depth: --indirect {spec!r}: expected caller=target[,target]", file=sys.stderr)
            return 2
        # "none": the function pointer is never set in this image (for example MAVLink's
        # signing callback when signing is not configured).
        indirect.setdefault(caller, set()).update(t for t in targets.split(",") if t and t != "none")
    errors: list[str] = []
    guessed: set[str] = set()

    def frame(name: str) -> int:
        if _norm(name) in frames:
            n, kind = frames[_norm(name)]
            if "dynamic" in kind and "bounded" not in kind:
                errors.append(f"{name}: dynamic stack frame ({kind})")
            return n
        guessed.add(name)
        return funcs[name]["prologue"] if name in funcs else 0

    memo: dict[str, tuple[int, list[str]]] = {}

    def depth(name: str, path: tuple[str, ...]) -> tuple[int, list[str]]:
        if name in path:
            errors.append("recursion: " + " -> ".join(path + (name,)))
            return 0, [name]
        if name in memo:
            return memo[name]
        f = funcs.get(name)
        if f is None:
            errors.append(f"{name}: called but not in the image")
            return 0, [name]
        callees = set(f["calls"])
        if f["indirect"]:
            if name not in indirect:
                errors.append(f"{name}: indirect call without --indirect {name}=...")
            callees |= indirect.get(name, set())
        best, best_path = 0, []
        for c in sorted(callees):
            d, p = depth(c, path + (name,))
            if d > best:
                best, best_path = d, p
        r = (frame(name) + best, [name] + best_path)
        memo[name] = r
        return r

    main_d, main_p = depth("Reset_Handler", ())
    total = main_d
    lines = [f"  main      {main_d:5d} B  {' > '.join(main_p)}"]
    for isr in a.isr:
        d, p = depth(isr, ())
        total += d + EXC_FRAME
        lines.append(f"  interrupt {d:5d} B + {EXC_FRAME} frame  {' > '.join(p)}")
    d, p = depth(a.fault, ())
    total += d + EXC_FRAME
    lines.append(f"  fault     {d:5d} B + {EXC_FRAME} frame  {' > '.join(p)}")
    if errors:
        for e in sorted(set(errors)):
            print(f"stack_depth: {e}", file=sys.stderr)
        return 1
    used_guess = sorted(g for g in guessed if any(g in memo[k][1] for k in memo))
    ok = total <= a.stack_bytes
    print(f"{a.elf.name}: worst-case stack {total} B of {a.stack_bytes} B reserved "
          f"({'OK' if ok else 'OVER'}); indirect calls resolved by --indirect: "
          f"{', '.join(sorted(indirect)) or 'none'}")
    print("\n".join(lines))
    if used_guess:
        print(f"  frames read from prologues (no .su): {', '.join(used_guess)}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
