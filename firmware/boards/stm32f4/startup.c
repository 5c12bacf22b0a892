/*
 * startup.c - vector table and reset of the STM32F405/407 (98 entries: 16 Cortex-M4 system
 * exceptions, 82 interrupts, RM0090 table 61).
 *
 * Built with the strict warning set except -pedantic: ISO C forbids converting the initial
 * stack pointer (an object address) into the function pointer type of the table's first
 * entry, and the fault vectors are naked functions in assembly. Both are what the hardware
 * requires; nothing else in the board is built without -pedantic.
 *
 * Reset: enable the FPU (the core library uses the hard-float ABI, so the compiler may emit
 * FPU register moves anywhere), copy .data from flash, zero .bss, leave .noinit alone (the
 * fault record and the RAM flash survive a reset), then main.
 */
#include <stdint.h>

#include "mec_hal.h"
#include "stm32f4_regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void board_timer_irq(void);
void board_usart_irq(void);
void board_fault(const uint32_t *frame, uint32_t kind);

typedef void (*vector_t)(void);

void Reset_Handler(void);
void Default_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);

__attribute__((noreturn)) void Reset_Handler(void)
{
    REG32(SCB_CPACR) |= 0xFu << 20; /* CP10, CP11 full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
    (void)main();
    for (;;) {
    }
}

/* The stacked frame is on MSP or PSP depending on EXC_RETURN bit 2. */
#define FAULT_ENTRY(name, kind)                                                                    \
    __attribute__((naked)) void name(void)                                                         \
    {                                                                                              \
        __asm__ volatile("tst lr, #4\n\t"                                                          \
                         "ite eq\n\t"                                                              \
                         "mrseq r0, msp\n\t"                                                       \
                         "mrsne r0, psp\n\t"                                                       \
                         "movs r1, %0\n\t"                                                         \
                         "b board_fault\n\t" ::"i"(kind));                                         \
    }

FAULT_ENTRY(HardFault_Handler, MEC_HAL_FAULT_HARD)
FAULT_ENTRY(MemManage_Handler, MEC_HAL_FAULT_MEM)
FAULT_ENTRY(BusFault_Handler, MEC_HAL_FAULT_BUS)
FAULT_ENTRY(UsageFault_Handler, MEC_HAL_FAULT_USAGE)
/* NMI and interrupts nobody enabled: treated as faults, so that a stray one stops the motors. */
FAULT_ENTRY(Default_Handler, MEC_HAL_FAULT_SOFTWARE)

/* Every entry defaults to Default_Handler first, then the handled ones override it: the
 * override is the intent, so GCC's -Woverride-init is silenced for this table only. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Woverride-init"
__attribute__((section(".isr_vector"), used)) const vector_t vectors[16 + IRQ_COUNT] = {
    [0] = (vector_t)&_estack,
    [1] = Reset_Handler,
    [2] = Default_Handler,  /* NMI */
    [3] = HardFault_Handler,
    [4] = MemManage_Handler,
    [5] = BusFault_Handler,
    [6] = UsageFault_Handler,
    [7 ... 15] = Default_Handler, /* reserved, SVCall, debug monitor, PendSV, SysTick */
    [16 ... 16 + IRQ_COUNT - 1] = Default_Handler,
    [16 + IRQ_TIM2] = board_timer_irq,
    [16 + IRQ_TIM3] = board_timer_irq,
    [16 + IRQ_TIM4] = board_timer_irq,
    [16 + IRQ_TIM5] = board_timer_irq,
    [16 + IRQ_TIM6] = board_timer_irq,
    [16 + IRQ_TIM7] = board_timer_irq,
    [16 + IRQ_USART1] = board_usart_irq,
    [16 + IRQ_USART2] = board_usart_irq,
    [16 + IRQ_USART3] = board_usart_irq,
    [16 + IRQ_USART6] = board_usart_irq,
};
#pragma GCC diagnostic pop
