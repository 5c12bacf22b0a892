/*
 * stm32f4_regs.h - the STM32F405/407 registers this board uses, from the register maps of the
 * reference manual RM0090 (section numbers in brackets) and the Cortex-M4 generic user guide
 * (system control block, NVIC). Every absolute address of the board lives in this file.
 *
 * Access is through REG32(base + offset): one volatile 32-bit access per read or write, which
 * is what the peripherals require (RM0090 2.2: peripheral registers are accessed by words).
 */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* ---- memory map [2.3] ------------------------------------------------------------------ */
#define FLASH_MEM_BASE 0x08000000u
#define SRAM1_BASE     0x20000000u
#define CCM_BASE       0x10000000u

/* ---- RCC [6.3] ------------------------------------------------------------------------- */
#define RCC_BASE     0x40023800u
#define RCC_CR       (RCC_BASE + 0x00u)
#define RCC_PLLCFGR  (RCC_BASE + 0x04u)
#define RCC_CFGR     (RCC_BASE + 0x08u)
#define RCC_AHB1ENR  (RCC_BASE + 0x30u)
#define RCC_APB1ENR  (RCC_BASE + 0x40u)
#define RCC_APB2ENR  (RCC_BASE + 0x44u)
#define RCC_CSR      (RCC_BASE + 0x74u)
#define RCC_CR_HSION   (1u << 0)
#define RCC_CR_HSIRDY  (1u << 1)
#define RCC_CR_HSEON   (1u << 16)
#define RCC_CR_HSERDY  (1u << 17)
#define RCC_CR_CSSON   (1u << 19)
#define RCC_CR_PLLON   (1u << 24)
#define RCC_CR_PLLRDY  (1u << 25)
#define RCC_PLLCFGR_SRC_HSE (1u << 22)
#define RCC_CFGR_SW_PLL     2u
#define RCC_CFGR_SWS_MASK   (3u << 2)
#define RCC_CFGR_SWS_PLL    (2u << 2)
#define RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define RCC_CSR_RMVF     (1u << 24)
#define RCC_CSR_PORRSTF  (1u << 27)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_AHB1ENR_DMA1 (1u << 21)
#define RCC_AHB1ENR_DMA2 (1u << 22)

/* ---- flash interface [3.9] ------------------------------------------------------------- */
#define FLASH_IF_BASE 0x40023C00u
#define FLASH_ACR  (FLASH_IF_BASE + 0x00u)
#define FLASH_KEYR (FLASH_IF_BASE + 0x04u)
#define FLASH_SR   (FLASH_IF_BASE + 0x0Cu)
#define FLASH_CR   (FLASH_IF_BASE + 0x10u)
#define FLASH_KEY1 0x45670123u
#define FLASH_KEY2 0xCDEF89ABu
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN   (1u << 9)
#define FLASH_ACR_DCEN   (1u << 10)
#define FLASH_SR_EOP     (1u << 0)
#define FLASH_SR_ERRORS  (0xF2u)          /* OPERR, WRPERR, PGAERR, PGPERR, PGSERR */
#define FLASH_SR_BSY     (1u << 16)
#define FLASH_CR_PG      (1u << 0)
#define FLASH_CR_SER     (1u << 1)
#define FLASH_CR_SNB(n)  ((uint32_t)(n) << 3)
#define FLASH_CR_PSIZE32 (2u << 8)
#define FLASH_CR_STRT    (1u << 16)
#define FLASH_CR_LOCK    (1u << 31)

/* ---- GPIO [8.4], ports A..I at 0x400 steps --------------------------------------------- */
#define GPIO_BASE(port) (0x40020000u + 0x400u * (uint32_t)(port))
#define GPIO_MODER(p)   (GPIO_BASE(p) + 0x00u)
#define GPIO_OSPEEDR(p) (GPIO_BASE(p) + 0x08u)
#define GPIO_PUPDR(p)   (GPIO_BASE(p) + 0x0Cu)
#define GPIO_BSRR(p)    (GPIO_BASE(p) + 0x18u)
#define GPIO_AFRL(p)    (GPIO_BASE(p) + 0x20u)
#define GPIO_AFRH(p)    (GPIO_BASE(p) + 0x24u)
#define GPIO_MODE_OUT 1u
#define GPIO_MODE_AF  2u

/* ---- timers [14.4 advanced TIM1/8, 18.4 TIM2..5, 20.4 TIM6/7] --------------------------- */
#define TIM_CR1   0x00u
#define TIM_SMCR  0x08u
#define TIM_DIER  0x0Cu
#define TIM_SR    0x10u
#define TIM_EGR   0x14u
#define TIM_CCMR1 0x18u
#define TIM_CCMR2 0x1Cu
#define TIM_CCER  0x20u
#define TIM_CNT   0x24u
#define TIM_PSC   0x28u
#define TIM_ARR   0x2Cu
#define TIM_CCR1  0x34u
#define TIM_BDTR  0x44u
#define TIM_CR1_CEN  (1u << 0)
#define TIM_CR1_ARPE (1u << 7)
#define TIM_DIER_UIE (1u << 0)
#define TIM_SR_UIF   (1u << 0)
#define TIM_EGR_UG   (1u << 0)
#define TIM_SMCR_SMS_ENC3 3u            /* encoder mode 3: count on both edges of TI1 and TI2 */
#define TIM_CCMR_CC1S_TI1 (1u << 0)
#define TIM_CCMR_CC2S_TI2 (1u << 8)
#define TIM_CCMR_IC1F(f) ((uint32_t)(f) << 4)
#define TIM_CCMR_IC2F(f) ((uint32_t)(f) << 12)
#define TIM_CCMR_OC_PWM1 (6u << 4)       /* OCxM = 110, shifted by 8 for the odd channel */
#define TIM_CCMR_OCPE    (1u << 3)
#define TIM_CCER_CC1P    (1u << 1)
#define TIM_BDTR_MOE     (1u << 15)

/* ---- USART [30.6] ---------------------------------------------------------------------- */
#define USART_SR   0x00u
#define USART_DR   0x04u
#define USART_BRR  0x08u
#define USART_CR1  0x0Cu
#define USART_CR3  0x14u
#define USART_SR_ORE  (1u << 3)
#define USART_SR_RXNE (1u << 5)
#define USART_SR_TXE  (1u << 7)
#define USART_CR1_RE     (1u << 2)
#define USART_CR1_TE     (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_UE     (1u << 13)
#define USART_CR3_DMAR (1u << 6)
#define USART_CR3_DMAT (1u << 7)

/* ---- DMA [10.5]: stream s of a controller at base + 0x10 + 0x18 s ------------------------ */
#define DMA1_BASE 0x40026000u
#define DMA2_BASE 0x40026400u
#define DMA_LISR  0x00u
#define DMA_HISR  0x04u
#define DMA_LIFCR 0x08u
#define DMA_HIFCR 0x0Cu
#define DMA_SCR(s)   (0x10u + 0x18u * (uint32_t)(s))
#define DMA_SNDTR(s) (0x14u + 0x18u * (uint32_t)(s))
#define DMA_SPAR(s)  (0x18u + 0x18u * (uint32_t)(s))
#define DMA_SM0AR(s) (0x1Cu + 0x18u * (uint32_t)(s))
#define DMA_SCR_EN     (1u << 0)
#define DMA_SCR_DIR_M2P (1u << 6)
#define DMA_SCR_CIRC   (1u << 8)
#define DMA_SCR_MINC   (1u << 10)
#define DMA_SCR_CHSEL(c) ((uint32_t)(c) << 25)
/* The six flags of stream s in LISR/HISR (and their clear bits in LIFCR/HIFCR): streams 0..3
 * in the low register at bit offsets 0, 6, 16, 22, streams 4..7 likewise in the high one. */
#define DMA_FLAG_SHIFT(s) ((((s) & 3u) == 0u) ? 0u : (((s) & 3u) == 1u) ? 6u : (((s) & 3u) == 2u) ? 16u : 22u)
#define DMA_ALL_FLAGS 0x3Du

/* ---- bxCAN [32.9] ---------------------------------------------------------------------- */
#define CAN1_BASE 0x40006400u
#define CAN_MCR  (CAN1_BASE + 0x000u)
#define CAN_MSR  (CAN1_BASE + 0x004u)
#define CAN_TSR  (CAN1_BASE + 0x008u)
#define CAN_RF0R (CAN1_BASE + 0x00Cu)
#define CAN_BTR  (CAN1_BASE + 0x01Cu)
#define CAN_TIR(m)  (CAN1_BASE + 0x180u + 0x10u * (uint32_t)(m))
#define CAN_TDTR(m) (CAN1_BASE + 0x184u + 0x10u * (uint32_t)(m))
#define CAN_TDLR(m) (CAN1_BASE + 0x188u + 0x10u * (uint32_t)(m))
#define CAN_TDHR(m) (CAN1_BASE + 0x18Cu + 0x10u * (uint32_t)(m))
#define CAN_RI0R  (CAN1_BASE + 0x1B0u)
#define CAN_RDT0R (CAN1_BASE + 0x1B4u)
#define CAN_RDL0R (CAN1_BASE + 0x1B8u)
#define CAN_RDH0R (CAN1_BASE + 0x1BCu)
#define CAN_FMR   (CAN1_BASE + 0x200u)
#define CAN_FM1R  (CAN1_BASE + 0x204u)
#define CAN_FS1R  (CAN1_BASE + 0x20Cu)
#define CAN_FFA1R (CAN1_BASE + 0x214u)
#define CAN_FA1R  (CAN1_BASE + 0x21Cu)
#define CAN_FR1(b) (CAN1_BASE + 0x240u + 8u * (uint32_t)(b))
#define CAN_FR2(b) (CAN1_BASE + 0x244u + 8u * (uint32_t)(b))
#define CAN_MCR_INRQ  (1u << 0)
#define CAN_MCR_SLEEP (1u << 1)
#define CAN_MCR_TXFP  (1u << 2)
#define CAN_MCR_ABOM  (1u << 6)
#define CAN_MSR_INAK  (1u << 0)
#define CAN_TSR_TME0  (1u << 26)
#define CAN_TSR_CODE_SHIFT 24u
#define CAN_RF0R_FMP0  3u
#define CAN_RF0R_FOVR0 (1u << 4)
#define CAN_RF0R_RFOM0 (1u << 5)
#define CAN_TIR_TXRQ (1u << 0)
#define CAN_TIR_IDE  (1u << 2)
#define CAN_FMR_FINIT (1u << 0)

/* ---- independent watchdog [19.4] ------------------------------------------------------- */
#define IWDG_BASE 0x40003000u
#define IWDG_KR  (IWDG_BASE + 0x00u)
#define IWDG_PR  (IWDG_BASE + 0x04u)
#define IWDG_RLR (IWDG_BASE + 0x08u)
#define IWDG_SR  (IWDG_BASE + 0x0Cu)
#define IWDG_KEY_START  0xCCCCu
#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_UNLOCK 0x5555u

/* ---- Cortex-M4 system control block and NVIC (ARM DUI 0553, 4.2 and 4.3) ---------------- */
#define SCB_ICSR  0xE000ED04u
#define SCB_VTOR  0xE000ED08u
#define SCB_AIRCR 0xE000ED0Cu
#define SCB_CCR   0xE000ED14u
#define SCB_SHCSR 0xE000ED24u
#define SCB_CFSR  0xE000ED28u
#define SCB_HFSR  0xE000ED2Cu
#define SCB_MMFAR 0xE000ED34u
#define SCB_BFAR  0xE000ED38u
#define SCB_CPACR 0xE000ED88u
#define SCB_AIRCR_RESET   (0x05FAu << 16 | 1u << 2)   /* VECTKEY | SYSRESETREQ */
#define SCB_SHCSR_ENABLES (7u << 16)                  /* MemManage, BusFault, UsageFault */
#define SCB_CCR_DIV0_TRP  (1u << 4)
#define SCB_CFSR_MMARVALID (1u << 7)
#define SCB_CFSR_BFARVALID (1u << 15)
#define NVIC_ISER(n) (0xE000E100u + 4u * (uint32_t)(n))
#define NVIC_IPR(n)  (0xE000E400u + (uint32_t)(n))     /* byte-wide priority registers */

/* ---- interrupt numbers of the STM32F405/407 [12.2, table 61] -------------------------- */
#define IRQ_CAN1_RX0 20u
#define IRQ_TIM2     28u
#define IRQ_TIM3     29u
#define IRQ_TIM4     30u
#define IRQ_USART1   37u
#define IRQ_USART2   38u
#define IRQ_USART3   39u
#define IRQ_TIM5     50u
#define IRQ_TIM6     54u
#define IRQ_TIM7     55u
#define IRQ_USART6   71u
#define IRQ_COUNT    82u

#endif /* STM32F4_REGS_H */
