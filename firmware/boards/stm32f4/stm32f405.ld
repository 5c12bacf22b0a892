/*
 * stm32f405.ld - memory layout of the STM32F405/407 image (RM0090 2.3, 3.3 table 5).
 *
 * Flash: sector 0 (16 KiB at 0x08000000) holds the vector table and, at the fixed offset
 * 0x200, the image header; sectors 1 and 2 (0x08004000, 0x08008000) are the parameter storage
 * and are never part of the image, so flashing an ELF or HEX leaves the parameters alone;
 * code, constants and the initial values of .data start at sector 3 (0x0800C000).
 * RAM: the stack at the bottom of SRAM1, so that an overflow runs into the unmapped addresses
 * below 0x20000000 and faults instead of overwriting data; then .data, .bss, .noinit (not
 * zeroed at reset). The 64 KiB CCM (no DMA access) is declared for data that wants it; QEMU's
 * netduinoplus2 has no CCM, so nothing the QEMU image needs may live there.
 */
ENTRY(Reset_Handler)

STACK_BYTES = DEFINED(STACK_BYTES) ? STACK_BYTES : 4096;

MEMORY
{
    FLASH_BOOT (rx)  : ORIGIN = 0x08000000, LENGTH = 16K
    FLASH_PARAM (r)  : ORIGIN = 0x08004000, LENGTH = 32K
    FLASH (rx)       : ORIGIN = 0x0800C000, LENGTH = 1024K - 48K
    RAM (rwx)        : ORIGIN = 0x20000000, LENGTH = 128K
    CCM (rw)         : ORIGIN = 0x10000000, LENGTH = 64K
}

SECTIONS
{
    .isr_vector :
    {
        __vectors_start = .;
        KEEP(*(.isr_vector))
        FILL(0xFF);
        . = 0x200;
        KEEP(*(.image_header))
        __boot_end = .;
    } > FLASH_BOOT

    .text :
    {
        __main_start = .;
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_bottom = .;
        . += STACK_BYTES;
        . = ALIGN(8);
        _estack = .;
    } > RAM

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);
    __main_end = LOADADDR(.data) + SIZEOF(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    .noinit (NOLOAD) :
    {
        . = ALIGN(4);
        *(.noinit .noinit.*)
        . = ALIGN(4);
        __ram_end_used = .;
    } > RAM

    .ccm (NOLOAD) : { *(.ccm .ccm.*) } > CCM

    /DISCARD/ : { *(.ARM.attributes.discard) }
}

ASSERT(__boot_end <= 0x08000200 + 64, "the image header must follow the vector table at 0x200")
ASSERT(__main_start == 0x0800C000, "the main region must start at sector 3")
