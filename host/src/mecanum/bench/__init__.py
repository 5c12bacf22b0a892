"""Performance measurement of the firmware core.

``mecanum.bench.arm`` runs functions of an ARM Cortex-M ELF image under the
unicorn emulator and counts the instructions they execute;
``mecanum.bench.firmware`` measures the control tick of the fixed-point core
and of the single-precision float tick on each target; ``mecanum.bench.report``
prints every ``build/bench/*.json`` as one table.
"""
