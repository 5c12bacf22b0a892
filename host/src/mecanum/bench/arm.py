"""Run functions of an ARM Cortex-M ELF image under unicorn and count instructions.

The runner does what a C runtime start-up and a debugger would: it maps the
image's loadable segments at their run addresses (``.data`` gets its initial
contents and ``.bss`` its zeros directly, so the image needs no start-up code),
gives the call a stack, sets the link register to a return trap, passes
integer and pointer arguments as the AAPCS does and runs until the function
returns to the trap.

What is counted: every instruction that unicorn executes between the
function's first instruction and its return, counted one by one through a
``UC_HOOK_CODE`` hook. Instructions inside an IT block whose condition fails
are counted too (the core still spends an issue slot on them); the return trap
itself is not. These are instructions, not cycles: unicorn models no
pipeline, no wait states and no multi-cycle instructions.

CPU models: ``cortex-m3`` and ``cortex-m4`` run on unicorn's models of the same
name (the M4 with its FPU enabled through CPACR). unicorn has no Cortex-M0+
model; ``cortex-m0plus`` runs on its Cortex-M0 model, the same ARMv6-M
instruction set (the M0+ differs in pipeline length and in the optional MPU
and single-cycle I/O port, none of which changes what instructions execute).
An ARMv7-M instruction in an M0+ image is therefore refused as undefined, as
on the part. The engine is opened in Thumb mode without ``UC_MODE_MCLASS``:
with that flag unicorn 2.1 ignores the model asked for and builds a Cortex-M33
(ARMv8-M with DSP and FPU); the Cortex-M models are M-profile by themselves,
and the runner checks that the model it asked for is the one it got.

Memory: the image's segments (flash and RAM as its linker script placed them),
a stack of ``stack_size_bytes`` below ``STACK_TOP`` and a scratch arena at
``SCRATCH_BASE`` from which :meth:`ArmRunner.alloc` hands out buffers for
pointer arguments. Anything else is unmapped, so a stray access faults.

Errors: :class:`ArmArgumentError` (a ``ValueError``) for bad arguments,
unknown targets and missing symbols; :class:`EmulationFault` when the code
faults (unmapped access, undefined instruction, exception);
:class:`InstructionLimitExceeded` when a call runs longer than its limit.
"""

from __future__ import annotations

import bisect
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import unicorn
from elftools.elf.constants import P_FLAGS
from elftools.elf.elffile import ELFFile
from unicorn import arm_const

__all__ = [
    "ArmArgumentError",
    "ArmRunner",
    "ArmTarget",
    "CallResult",
    "EmulationFault",
    "InstructionLimitExceeded",
    "Symbol",
    "TARGETS",
]

PAGE_BYTES = 0x1000
#: Where the return trap lives: outside every region a Cortex-M image uses,
#: and not an EXC_RETURN value (0xFFFFFFxx), which an M-profile core would
#: treat as an exception return.
TRAP_ADDRESS = 0x0FFF_F000
SCRATCH_BASE = 0x2800_0000
STACK_TOP = 0x2A00_0000
DEFAULT_INSTRUCTION_LIMIT = 5_000_000


class ArmArgumentError(ValueError):
    """A bad argument to the runner: unknown target, missing symbol, bad size."""


class EmulationFault(RuntimeError):
    """The emulated code faulted: unmapped access, undefined instruction, exception."""

    def __init__(self, message: str, pc: int | None = None) -> None:
        super().__init__(message)
        self.pc = pc


class InstructionLimitExceeded(EmulationFault):
    """A call executed more instructions than its limit (runaway code)."""


@dataclass(frozen=True)
class ArmTarget:
    """A Cortex-M target: its build name and the unicorn CPU model that runs it."""

    name: str
    cpu_model: int
    has_fpu: bool
    note: str


TARGETS: dict[str, ArmTarget] = {
    "cortex-m0plus": ArmTarget(
        "cortex-m0plus", arm_const.UC_CPU_ARM_CORTEX_M0, False,
        "unicorn Cortex-M0 model (ARMv6-M, same instruction set as the M0+)"),
    "cortex-m3": ArmTarget(
        "cortex-m3", arm_const.UC_CPU_ARM_CORTEX_M3, False, "unicorn Cortex-M3 model"),
    "cortex-m4": ArmTarget(
        "cortex-m4", arm_const.UC_CPU_ARM_CORTEX_M4, True,
        "unicorn Cortex-M4 model, FPU enabled"),
}


@dataclass(frozen=True)
class Symbol:
    """An ELF symbol; ``address`` has the Thumb bit cleared for functions."""

    name: str
    address: int
    size: int
    is_function: bool


@dataclass
class CallResult:
    """What one call returned and what it cost.

    ``r0``/``r1`` are the return registers (a 64-bit result is
    ``r0 | r1 << 32``); ``instructions`` is the exact count of executed
    instructions (-1 for a call made with ``count=False``). ``inclusive`` maps each tracked function to the instructions
    executed while it was active (itself and its callees), summed over all its
    activations; ``flat`` (when asked for) maps each function symbol to the
    instructions executed inside its own body.
    """

    r0: int
    r1: int
    instructions: int
    inclusive: dict[str, int] = field(default_factory=dict)
    flat: dict[str, int] = field(default_factory=dict)

    @property
    def r0_signed(self) -> int:
        return self.r0 - (1 << 32) if self.r0 & 0x8000_0000 else self.r0


class _LimitHit(Exception):
    pass


def _align_down(value: int, align: int) -> int:
    return value & ~(align - 1)


def _align_up(value: int, align: int) -> int:
    return (value + align - 1) & ~(align - 1)


class ArmRunner:
    """One ELF image loaded into one emulated Cortex-M core.

    Not thread-safe; each instance owns its own unicorn engine. Memory written
    by calls persists between calls (the controller state lives there), until
    :meth:`reload` restores the image's initial RAM contents.
    """

    def __init__(
        self,
        elf_path: str | Path,
        target: str,
        *,
        stack_size_bytes: int = 64 * 1024,
        scratch_size_bytes: int = 1024 * 1024,
        instruction_limit: int = DEFAULT_INSTRUCTION_LIMIT,
    ) -> None:
        if target not in TARGETS:
            raise ArmArgumentError(
                f"target: unknown Cortex-M target {target!r}; expected one of {sorted(TARGETS)}")
        for pname, value in (("stack_size_bytes", stack_size_bytes),
                             ("scratch_size_bytes", scratch_size_bytes)):
            if value <= 0 or value % PAGE_BYTES:
                raise ArmArgumentError(
                    f"{pname}: must be a positive multiple of {PAGE_BYTES}, got {value}")
        if instruction_limit <= 0:
            raise ArmArgumentError(f"instruction_limit: must be positive, got {instruction_limit}")
        self.path = Path(elf_path)
        if not self.path.is_file():
            raise ArmArgumentError(f"elf_path: no such file {str(self.path)!r}")
        self.target = TARGETS[target]
        self.instruction_limit = instruction_limit
        self._stack_size = stack_size_bytes
        self._scratch_size = scratch_size_bytes
        self._scratch_next = SCRATCH_BASE

        with self.path.open("rb") as f:
            elf = ELFFile(f)
            if elf["e_machine"] != "EM_ARM" or elf.elfclass != 32 or not elf.little_endian:
                raise ArmArgumentError(f"elf_path: {self.path} is not a 32-bit little-endian ARM ELF")
            self._segments = [
                (seg["p_vaddr"], seg.data(), seg["p_memsz"], bool(seg["p_flags"] & P_FLAGS.PF_W))
                for seg in elf.iter_segments()
                if seg["p_type"] == "PT_LOAD" and seg["p_memsz"] > 0
            ]
            self._symbols = self._read_symbols(elf)
            bodies = self._function_bodies(elf)
        if not self._segments:
            raise ArmArgumentError(f"elf_path: {self.path} has no loadable segment")
        # Every function body, file-local ones sharing a name included (gcc names the
        # specialised copies of a static function the same in each file, e.g.
        # mec_ctl_dot_parts.constprop.0), so that each address is found in its own.
        funcs = sorted(bodies)
        self._func_starts = [f[0] for f in funcs]
        self._funcs = funcs

        # Not UC_MODE_MCLASS: with it, unicorn 2.1 ignores the model asked for and
        # always builds a Cortex-M33 (ARMv8-M Mainline, with DSP and FPU). The
        # Cortex-M models are M-profile by themselves.
        self.uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB)
        self.uc.ctl_set_cpu_model(self.target.cpu_model)
        if self.uc.ctl_get_cpu_model() != self.target.cpu_model:
            raise EmulationFault(f"unicorn did not select the CPU model for {target}")
        self._map_memory()
        self.reload()
        self._interrupt: int | None = None
        self.uc.hook_add(unicorn.UC_HOOK_INTR, self._on_interrupt)

    # ---- loading -------------------------------------------------------------
    @staticmethod
    def _read_symbols(elf: ELFFile) -> dict[str, Symbol]:
        table = elf.get_section_by_name(".symtab")
        symbols: dict[str, Symbol] = {}
        if table is None:
            return symbols
        for sym in table.iter_symbols():
            kind = sym["st_info"]["type"]
            if kind not in ("STT_FUNC", "STT_OBJECT") or not sym.name:
                continue
            is_func = kind == "STT_FUNC"
            addr = sym["st_value"] & ~1 if is_func else sym["st_value"]
            new = Symbol(sym.name, addr, sym["st_size"], is_func)
            old = symbols.get(sym.name)
            # A global definition wins over a file-local one of the same name.
            if old is None or sym["st_info"]["bind"] == "STB_GLOBAL":
                symbols[sym.name] = new
        return symbols

    @staticmethod
    def _function_bodies(elf: ELFFile) -> list[tuple[int, int, str]]:
        """(start, end, name) of every sized function symbol, duplicates of a name included."""
        table = elf.get_section_by_name(".symtab")
        if table is None:
            return []
        return [(sym["st_value"] & ~1, (sym["st_value"] & ~1) + sym["st_size"], sym.name)
                for sym in table.iter_symbols()
                if sym["st_info"]["type"] == "STT_FUNC" and sym.name and sym["st_size"] > 0]

    def _map_memory(self) -> None:
        ranges = sorted((_align_down(a, PAGE_BYTES), _align_up(a + size, PAGE_BYTES))
                        for a, _, size, _ in self._segments)
        ranges += [(TRAP_ADDRESS, TRAP_ADDRESS + PAGE_BYTES),
                   (SCRATCH_BASE, SCRATCH_BASE + self._scratch_size),
                   (STACK_TOP - self._stack_size, STACK_TOP)]
        merged: list[list[int]] = []
        for lo, hi in sorted(ranges):
            if merged and lo <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        for lo, hi in merged:
            self.uc.mem_map(lo, hi - lo, unicorn.UC_PROT_ALL)
        # The trap holds an undefined instruction: if the stop at the trap were
        # ever missed, the run faults instead of running on.
        self.uc.mem_write(TRAP_ADDRESS, b"\xfe\xde" * 4)

    def reload(self) -> None:
        """Restore every segment's initial contents, clear scratch and stack."""
        for addr, data, memsz, _ in self._segments:
            self.uc.mem_write(addr, data + bytes(memsz - len(data)))
        self.uc.mem_write(SCRATCH_BASE, bytes(self._scratch_size))
        self.uc.mem_write(STACK_TOP - self._stack_size, bytes(self._stack_size))
        self._scratch_next = SCRATCH_BASE
        if self.target.has_fpu:
            # CPACR: full access to CP10 and CP11, as start-up code on the part does.
            cpacr = self.uc.reg_read(arm_const.UC_ARM_REG_C1_C0_2)
            self.uc.reg_write(arm_const.UC_ARM_REG_C1_C0_2, cpacr | (0xF << 20))
            self.uc.reg_write(arm_const.UC_ARM_REG_FPEXC, 0x4000_0000)

    # ---- symbols and memory ----------------------------------------------------
    def symbol(self, name: str) -> Symbol:
        """The symbol called ``name``; :class:`ArmArgumentError` if absent."""
        try:
            return self._symbols[name]
        except KeyError:
            raise ArmArgumentError(f"symbol: {name!r} is not defined in {self.path.name}") from None

    def has_symbol(self, name: str) -> bool:
        return name in self._symbols

    @property
    def symbols(self) -> dict[str, Symbol]:
        return dict(self._symbols)

    def function_at(self, address: int) -> str | None:
        """Name of the function symbol whose body contains ``address``."""
        i = bisect.bisect_right(self._func_starts, address) - 1
        if i >= 0 and address < self._funcs[i][1]:
            return self._funcs[i][2]
        return None

    def alloc(self, size: int, align: int = 8) -> int:
        """A zeroed buffer of ``size`` bytes in the scratch arena; its address."""
        if size <= 0:
            raise ArmArgumentError(f"size: must be positive, got {size}")
        if align <= 0 or align & (align - 1):
            raise ArmArgumentError(f"align: must be a power of two, got {align}")
        addr = _align_up(self._scratch_next, align)
        if addr + size > SCRATCH_BASE + self._scratch_size:
            raise ArmArgumentError(
                f"size: {size} bytes do not fit in the scratch arena "
                f"({SCRATCH_BASE + self._scratch_size - addr} bytes left)")
        self._scratch_next = addr + size
        self.uc.mem_write(addr, bytes(size))
        return addr

    def reset_scratch(self) -> None:
        """Forget every :meth:`alloc` buffer (their memory is reused)."""
        self._scratch_next = SCRATCH_BASE

    def write(self, address: int, data: bytes) -> None:
        try:
            self.uc.mem_write(address, bytes(data))
        except unicorn.UcError as err:
            raise ArmArgumentError(f"address: cannot write {len(data)} bytes at 0x{address:08x}: {err}") from None

    def read(self, address: int, size: int) -> bytes:
        try:
            return bytes(self.uc.mem_read(address, size))
        except unicorn.UcError as err:
            raise ArmArgumentError(f"address: cannot read {size} bytes at 0x{address:08x}: {err}") from None

    def read_symbol(self, name: str) -> bytes:
        sym = self.symbol(name)
        return self.read(sym.address, sym.size)

    def read_u32(self, address: int) -> int:
        return int(struct.unpack("<I", self.read(address, 4))[0])

    # ---- calls -----------------------------------------------------------------
    def _on_interrupt(self, uc: unicorn.Uc, intno: int, user_data: object) -> None:
        self._interrupt = intno
        uc.emu_stop()

    def _describe(self, pc: int) -> str:
        fn = self.function_at(pc)
        where = f"{fn}+0x{pc - self._symbols[fn].address:x}" if fn else "no function"
        return f"pc=0x{pc:08x} ({where})"

    def call(
        self,
        name: str,
        *args: int,
        instruction_limit: int | None = None,
        track: Iterable[str] = (),
        flat: bool = False,
        count: bool = True,
    ) -> CallResult:
        """Call function ``name`` with integer/pointer ``args`` and count its instructions.

        The first four arguments go in r0-r3 and the rest on the stack, as
        32-bit words (AAPCS); floating-point arguments are not supported.
        ``track`` names functions whose inclusive counts are wanted; ``flat``
        asks for a per-function exclusive profile (slower). ``count=False`` runs at
        full emulator speed without counting (``instructions`` is then -1); the
        instruction limit still applies, enforced by unicorn itself.
        """
        sym = self.symbol(name)
        if not sym.is_function:
            raise ArmArgumentError(f"name: symbol {name!r} is data, not a function")
        limit = self.instruction_limit if instruction_limit is None else instruction_limit
        if limit <= 0:
            raise ArmArgumentError(f"instruction_limit: must be positive, got {limit}")
        words = []
        for i, a in enumerate(args):
            if not isinstance(a, int) or not -(1 << 31) <= a < (1 << 32):
                raise ArmArgumentError(f"args[{i}]: must be an int that fits in 32 bits, got {a!r}")
            words.append(a & 0xFFFF_FFFF)
        tracked = [self.symbol(t) for t in track]
        for t in tracked:
            if not t.is_function:
                raise ArmArgumentError(f"track: symbol {t.name!r} is data, not a function")

        uc = self.uc
        sp = STACK_TOP - 64
        stacked = words[4:]
        if stacked:
            sp = _align_down(sp - 4 * len(stacked), 8)
            uc.mem_write(sp, struct.pack(f"<{len(stacked)}I", *stacked))
        regs = (arm_const.UC_ARM_REG_R0, arm_const.UC_ARM_REG_R1,
                arm_const.UC_ARM_REG_R2, arm_const.UC_ARM_REG_R3)
        for reg, word in zip(regs, words[:4] + [0] * (4 - min(4, len(words)))):
            uc.reg_write(reg, word)
        uc.reg_write(arm_const.UC_ARM_REG_SP, sp)
        uc.reg_write(arm_const.UC_ARM_REG_LR, TRAP_ADDRESS | 1)

        n_executed = 0
        inclusive: dict[str, int] = {t.name: 0 for t in tracked}
        per_address: dict[int, int] = {}
        # Active tracked calls: (name, return address, sp at entry, count at entry).
        active: list[tuple[str, int, int, int]] = []
        entries = {t.address: t.name for t in tracked}
        reg_sp, reg_lr = arm_const.UC_ARM_REG_SP, arm_const.UC_ARM_REG_LR

        def on_code(uc_: unicorn.Uc, address: int, size: int, _: object) -> None:
            nonlocal n_executed
            n_executed += 1
            if n_executed > limit:
                raise _LimitHit

        def on_code_profiled(uc_: unicorn.Uc, address: int, size: int, _: object) -> None:
            nonlocal n_executed
            if active and address == active[-1][1]:
                cur_sp = uc_.reg_read(reg_sp)
                # A tail call shares its caller's return address: unwind both.
                while active and address == active[-1][1] and cur_sp >= active[-1][2]:
                    fname, _, _, at = active.pop()
                    inclusive[fname] += n_executed - at
            if address in entries:
                active.append((entries[address], uc_.reg_read(reg_lr) & ~1,
                               uc_.reg_read(reg_sp), n_executed))
            if flat:
                per_address[address] = per_address.get(address, 0) + 1
            n_executed += 1
            if n_executed > limit:
                raise _LimitHit

        if not count and (tracked or flat):
            raise ArmArgumentError("count: track and flat need counting")
        hook = uc.hook_add(unicorn.UC_HOOK_CODE,
                           on_code_profiled if (tracked or flat) else on_code) if count else None
        self._interrupt = None
        limit_hit = False
        try:
            uc.emu_start(sym.address | 1, TRAP_ADDRESS, count=0 if count else limit)
        except _LimitHit:
            limit_hit = True
        except unicorn.UcError as err:
            pc = uc.reg_read(arm_const.UC_ARM_REG_PC)
            raise EmulationFault(f"{name}: {err} at {self._describe(pc)} after {n_executed} "
                                 "instructions", pc) from None
        finally:
            if hook is not None:
                uc.hook_del(hook)
        pc = uc.reg_read(arm_const.UC_ARM_REG_PC)
        if not count and pc != TRAP_ADDRESS and self._interrupt is None:
            limit_hit = True  # unicorn stopped after `limit` instructions
        if limit_hit or n_executed > limit:
            raise InstructionLimitExceeded(
                f"{name}: more than {limit} instructions executed (runaway?), stopped at "
                f"{self._describe(pc)}", pc)
        if self._interrupt is not None:
            raise EmulationFault(
                f"{name}: CPU exception {self._interrupt} (undefined instruction, breakpoint, "
                f"SVC or fault) at {self._describe(pc)} after {n_executed} instructions", pc)
        if pc != TRAP_ADDRESS:
            raise EmulationFault(f"{name}: stopped at {self._describe(pc)} without returning", pc)
        for fname, _, _, at in active:  # tracked calls still open at return
            inclusive[fname] += n_executed - at
        flat_by_func: dict[str, int] = {}
        for address, n in per_address.items():
            fn = self.function_at(address) or f"0x{address:08x}"
            flat_by_func[fn] = flat_by_func.get(fn, 0) + n
        return CallResult(uc.reg_read(arm_const.UC_ARM_REG_R0),
                          uc.reg_read(arm_const.UC_ARM_REG_R1),
                          n_executed if count else -1, inclusive, flat_by_func)

