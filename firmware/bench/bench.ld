/* Memory map of the benchmark images: an STM32F4-like part (flash at
 * 0x08000000, SRAM at 0x20000000). The images are never reset: the emulator
 * places .data and .bss at their run addresses itself and calls functions by
 * symbol, so there is no vector table and no start-up code. The functions the
 * runner calls live in .text.bench_api* and the constants it reads in .rodata.bench_api*,
 * both kept through --gc-sections. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

ENTRY(bench_entry)

SECTIONS
{
    .text :
    {
        KEEP(*(.text.bench_api*))
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
    } > FLASH

    .rodata :
    {
        KEEP(*(.rodata.bench_api*))
        *(.rodata .rodata.*)
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data :
    {
        *(.data .data.*)
    } > RAM AT > FLASH

    .bss (NOLOAD) :
    {
        *(.bss .bss.*)
        *(COMMON)
    } > RAM

    /DISCARD/ : { *(.comment) *(.ARM.attributes.discard) }
}
