#!/usr/bin/env python3
"""Static worst-case stack of omnislam-core's entry points on thumbv7em.

Builds tools/stack-probe (concrete instances of the core's generic entry
points at the default capacities) for thumbv7em-none-eabihf in release,
disassembles every object of it, its dependencies and the target's sysroot
(core, compiler_builtins) with llvm-objdump, and walks the call graph:

  frame(f)  = bytes of `push`/`vpush`/`str ..., [sp, #-N]!` + every
              `sub sp` (immediate, or a register loaded by movw/movt),
              summed over the whole function (conservative where a
              function shrinks its frame on some paths);
  worst(f)  = frame(f) + max(worst(callee)) over `bl` calls and tail
              calls (`b.w` to a symbol; counting the caller's frame there
              too is conservative).

Indirect calls (`blx rN`, a `bx rN` that is not a return) cannot be
followed: they are listed per entry point. The panic machinery
(core::panicking, the slice/str/option/result failure paths) is cut off
and counted: a panic ends in the firmware's panic handler, whose stack is
the firmware's. Recursion is reported.

Usage: scripts/stack-bound.py [--entries REGEX] [--json FILE]
(default entries: the probes and omnislam_core::sweep's public stages).
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

TARGET = "thumbv7em-none-eabihf"
ROOT = Path(__file__).resolve().parent.parent

PANIC = re.compile(
    r"^(core::panicking::|core::slice::index::.*fail|core::str::slice_error_fail|"
    r"core::option::(unwrap_failed|expect_failed)|core::result::unwrap_failed|"
    r"core::cell::panic_|core::slice::sort::shared::smallsort::panic_on_ord_violation|"
    r"core::fmt::|<.* as core::fmt::(Debug|Display)>::fmt|.*rust_begin_unwind)"
)

DEFAULT_ENTRIES = r"^(stack_probe_.*|omnislam_core::sweep::[a-z_]+::[a-z_]+)$"


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw).stdout


def build():
    """Builds the probe; returns the rlibs it links (from cargo's artifact
    messages, so that stale rlibs in the deps folder are not mixed in) and
    the sysroot's."""
    out = subprocess.run(
        ["cargo", "build", "--release", "-p", "omnislam-stack-probe", "--target", TARGET,
         "--message-format=json"],
        cwd=ROOT, check=True, text=True, stdout=subprocess.PIPE,
    ).stdout
    libs = []
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if msg.get("reason") == "compiler-artifact":
            libs += [Path(f) for f in msg.get("filenames", []) if f.endswith(".rlib")]
    sysroot = Path(run(["rustc", "--print", "sysroot"]).strip())
    libs += sorted((sysroot / "lib" / "rustlib" / TARGET / "lib").glob("*.rlib"))
    return libs


def objects(libs, tmp):
    """Extracts the ELF members of each rlib; returns their paths."""
    out = []
    for k, lib in enumerate(libs):
        d = Path(tmp) / f"{k}"
        d.mkdir()
        subprocess.run(["ar", "x", str(lib)], cwd=d, check=True)
        for f in sorted(d.iterdir()):
            with open(f, "rb") as fh:
                if fh.read(4) == b"\x7fELF":
                    out.append(f)
    return out


FUNC = re.compile(r"^[0-9a-f]+ <(.+)>:$")
SECTION = re.compile(r"^Disassembly of section \.text\.(.+):$")
INSN = re.compile(r"^\s*([0-9a-f]+):\s+(?:[0-9a-f]{2,4}\s+)*?\s*([a-z][a-z0-9.]*)\s*(.*)$")
RELOC = re.compile(r"^\s*[0-9a-f]+:\s+(R_ARM_\w+)\s+(\S+)")


def reglist_count(text):
    m = re.search(r"\{([^}]*)\}", text)
    if not m:
        return 0
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        r = re.match(r"([a-z]+)(\d+)\s*-\s*[a-z]+(\d+)", part)
        n += int(r.group(3)) - int(r.group(2)) + 1 if r else 1
    return n


def imm(text):
    m = re.search(r"#(-?0x[0-9a-f]+|-?\d+)", text)
    return int(m.group(1), 0) if m else None


def parse(obj, funcs, demangle):
    text = run(["llvm-objdump", "-d", "-r", "--no-show-raw-insn", f"--triple={TARGET}", str(obj)])
    cur = None
    last_insn = None
    regs = {}
    section_fn = None
    for line in text.splitlines():
        sec = SECTION.match(line)
        m = FUNC.match(line)
        if sec or m:
            # Each function has its section (`.text.NAME`); a label names a
            # further function in the same section (hand-written assembly).
            name = sec.group(1) if sec else m.group(1)
            if sec:
                section_fn = name
            elif name.startswith("$") or name.startswith(".L") or name == section_fn:
                continue
            cur = {"frame": 0, "calls": set(), "tails": set(), "indirect": 0, "dynamic": False}
            # The same instance may be compiled in several crates: keep each
            # copy and merge them (largest frame, all callees) afterwards.
            funcs.setdefault(name, []).append(cur)
            last_insn = None
            regs = {}
            continue
        if cur is None:
            continue
        r = RELOC.match(line)
        if r:
            kind, sym = r.groups()
            sym = re.sub(r"[+-]0x[0-9a-f]+$", "", sym)
            if last_insn in ("bl", "blx"):
                cur["calls"].add(sym)
            elif last_insn in ("b", "b.w") and kind in ("R_ARM_THM_JUMP24", "R_ARM_THM_JUMP19", "R_ARM_THM_CALL"):
                cur["tails"].add(sym)
            continue
        i = INSN.match(line)
        if not i:
            continue
        op, args = i.group(2), i.group(3)
        last_insn = op.split(".")[0] if op not in ("b.w",) else "b.w"
        base = op.split(".")[0]
        if base in ("push",) or (base == "stmdb" and args.startswith("sp!")):
            cur["frame"] += 4 * reglist_count(args)
        elif base == "vpush":
            size = 8 if re.search(r"\{d", args) else 4
            cur["frame"] += size * reglist_count(args)
        elif base == "str" and re.search(r"\[sp, #-\d+\]!", args):
            cur["frame"] += -imm(args.split("[sp,")[1])
        elif base in ("sub", "subw") and re.match(r"sp,\s*(sp,\s*)?", args):
            rest = re.sub(r"^sp,\s*(sp,\s*)?", "", args)
            if rest.startswith("#"):
                cur["frame"] += imm(rest)
            elif re.match(r"r\d+|ip|lr", rest):
                reg = rest.split()[0].rstrip(",")
                if reg in regs:
                    cur["frame"] += regs[reg]
                else:
                    cur["dynamic"] = True
        elif base in ("movw", "mov") and re.match(r"(r\d+|ip|lr),\s*#", args):
            reg = args.split(",")[0]
            regs[reg] = imm(args) & 0xFFFF if base == "movw" else imm(args)
        elif base == "movt" and re.match(r"(r\d+|ip|lr),\s*#", args):
            reg = args.split(",")[0]
            regs[reg] = (regs.get(reg, 0) & 0xFFFF) | (imm(args) << 16)
        elif base == "blx" and not re.match(r"^#|^0x|^[0-9a-f]+ <", args):
            cur["indirect"] += 1
        elif base == "bx" and args.strip() != "lr":
            cur["indirect"] += 1
        elif base in ("bl",) and "<" in args:
            pass  # resolved by its relocation


def demangle_all(names):
    try:
        out = run(["c++filt"], input="\n".join(names))
    except (OSError, subprocess.CalledProcessError):
        return {n: n for n in names}
    dem = out.splitlines()
    # Strip rustc's hash suffix ::h0123456789abcdef.
    # Strip rustc's hash suffix (::h0123456789abcdef) and crate
    # disambiguators (core[5585419f9effd512]).
    return {
        n: re.sub(r"\[[0-9a-f]+\]", "", re.sub(r"::h[0-9a-f]{16}$", "", d))
        for n, d in zip(names, dem)
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--entries", default=DEFAULT_ENTRIES)
    ap.add_argument("--json")
    args = ap.parse_args()
    libs = build()
    funcs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for obj in objects(libs, tmp):
            parse(obj, funcs, None)
    for name, copies in funcs.items():
        funcs[name] = {
            "frame": max(c["frame"] for c in copies),
            "calls": set().union(*(c["calls"] for c in copies)),
            "tails": set().union(*(c["tails"] for c in copies)),
            "indirect": max(c["indirect"] for c in copies),
            "dynamic": any(c["dynamic"] for c in copies),
        }
    names = demangle_all(list(funcs))
    memo, stack = {}, []
    recursion = set()

    def worst(f):
        if f in memo:
            return memo[f]
        if f in stack:
            recursion.add(names.get(f, f))
            return (0, [], 0, set(), 0, False)
        info = funcs.get(f)
        if info is None:
            return (0, [f"{f} (not found)"], 0, {f}, 0, False)
        if PANIC.match(names.get(f, f)):
            memo[f] = (0, [], 0, set(), 1, False)
            return memo[f]
        stack.append(f)
        best, path = 0, []
        indirect, missing, panics, dynamic = info["indirect"], set(), 0, info["dynamic"]
        for c in info["calls"] | info["tails"]:
            w, p, ind, miss, pan, dyn = worst(c)
            indirect += ind
            missing |= miss
            panics += pan
            dynamic |= dyn
            if w > best:
                best, path = w, p
        stack.pop()
        own = info["frame"]
        memo[f] = (own + best, [f"{names.get(f, f)} ({own} B)"] + path, indirect, missing, panics, dynamic)
        return memo[f]

    pat = re.compile(args.entries)
    rows = []
    for f in sorted(funcs, key=lambda n: names.get(n, n)):
        d = names.get(f, f)
        if pat.match(d):
            w, path, ind, miss, pan, dyn = worst(f)
            rows.append({"entry": d, "worst_bytes": w, "path": path, "indirect_calls": ind,
                         "unresolved": sorted(miss), "panic_paths": pan, "dynamic_frames": dyn})
    rows.sort(key=lambda r: -r["worst_bytes"])
    print(f"{'entry point':70} {'worst stack':>12}  indirect  dynamic")
    for r in rows:
        print(f"{r['entry'][:70]:70} {r['worst_bytes']:>10} B  {r['indirect_calls']:>8}  {str(r['dynamic_frames']):>7}")
    if recursion:
        print("recursion through:", ", ".join(sorted(recursion)))
    for r in rows[:8]:
        print(f"\n{r['entry']}: {r['worst_bytes']} B")
        for step in r["path"][:14]:
            print(f"    {step}")
        if r["unresolved"]:
            print("    unresolved:", ", ".join(r["unresolved"][:5]))
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "recursion": sorted(recursion)}, indent=1))


if __name__ == "__main__":
    sys.exit(main())
