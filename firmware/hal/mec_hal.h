/*
 * mec_hal.h - the functions a board provides to the layers above it (core loop, application,
 * parameter storage). A board is this header implemented, plus data (its board table).
 *
 * Boards: firmware/boards/stm32f4/ (the robot, and its QEMU variant), firmware/boards/sitl/
 * (a POSIX process). Nothing above the HAL touches a register, a file descriptor or a clock.
 *
 * Conventions:
 *  - Every function that can fail returns an int32_t: MEC_HAL_OK (0), a count (>= 0, said so
 *    below), or one of the negative MEC_ERR_HAL_* codes of this header (group -800 .. -849 of
 *    the status numbering in mecanum/mec_status.h; stable, never renumbered).
 *  - "ISR: yes" means the function may be called from the control tick interrupt; "ISR: no"
 *    means main loop only. No function blocks longer than stated; none allocates.
 *  - Motor outputs are OFF from reset until mec_hal_motors_arm succeeds, and go OFF on
 *    mec_hal_motors_disarm, on any fault handler, and on a watchdog reset.
 */
#ifndef MEC_HAL_H
#define MEC_HAL_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum mec_hal_const {
    MEC_HAL_MOTORS = 4,               /* motor outputs = encoders = wheels (MEC_WHEELS) */
    MEC_HAL_DUTY_FULL = 65536,        /* duty 1.0 in the Q16 duty of mec_hal_motors_set */
    MEC_HAL_FLASH_SECTORS = 2,        /* sectors reserved for parameter storage */
    MEC_HAL_FLASH_WORD = 4,           /* program unit of mec_hal_flash_program, bytes */
    MEC_HAL_CAN_DLC_MAX = 8
};

/* Status codes of the HAL, -800 .. -849. */
enum mec_hal_error {
    MEC_HAL_OK = 0,
    MEC_ERR_HAL_ARG = -800,           /* an argument out of its documented range (index, length) */
    MEC_ERR_HAL_NOT_ARMED = -801,     /* mec_hal_motors_set while disarmed: outputs stay off */
    MEC_ERR_HAL_ARM_REFUSED = -802,   /* arm refused: a fault is latched since boot */
    MEC_ERR_HAL_BUSY = -803,          /* a transmit queue is full; nothing was queued */
    MEC_ERR_HAL_FLASH_ERASE = -804,   /* the flash controller reported an erase error */
    MEC_ERR_HAL_FLASH_PROGRAM = -805, /* programming error, or read-back differs from the data */
    MEC_ERR_HAL_FLASH_ALIGN = -806,   /* flash offset or length not a multiple of the word */
    MEC_ERR_HAL_ABSENT = -807,        /* the board has no such peripheral (see its board table) */
    MEC_ERR_HAL_TIMEOUT = -808        /* a peripheral did not become ready in its time bound */
};

/* ---- board start and control tick ------------------------------------------------------ */

/*
 * Brings the board up: clocks, pins (motor outputs off), timers, serial, CAN, flash access.
 * Call once, first. Returns MEC_HAL_OK, or a negative code when the board's own description is
 * refused or a clock did not start; the serial link still works where it can, and the motors
 * then stay latched off (mec_hal_fault_latched). ISR: no.
 */
int32_t mec_hal_init(void);

/* From now on calls fn(ctx) from the control tick interrupt at mec_hal_tick_hz(); fn NULL
 * stops the calls. Returns MEC_HAL_OK. fn must return within one period (an overrun is
 * counted in mec_hal_stats). ISR: no. */
int32_t mec_hal_tick_start(void (*fn)(void *ctx), void *ctx);
uint32_t mec_hal_tick_hz(void);

/* ---- time ------------------------------------------------------------------------------ */

/* Microseconds since boot, monotonic, 64 bits (never wraps in practice). ISR: yes. O(1). */
uint64_t mec_hal_time_us(void);

/* ---- motors ---------------------------------------------------------------------------- */

/*
 * Enables the motor outputs (outputs stay at zero duty until the next mec_hal_motors_set).
 * Returns MEC_HAL_OK, or MEC_ERR_HAL_ARM_REFUSED while a fault is latched (a fault recorded
 * by a fault handler in this boot, see mec_hal_fault_*). ISR: yes.
 */
int32_t mec_hal_motors_arm(void);

/* All outputs off (zero duty, bridges disabled where the board can). Cannot fail. ISR: yes. */
void mec_hal_motors_disarm(void);

bool mec_hal_motors_armed(void);

/*
 * Sets the four duty cycles, signed Q16: -MEC_HAL_DUTY_FULL .. +MEC_HAL_DUTY_FULL, positive
 * drives the wheel forward (docs/conventions.md). Index i is wheel i+1. A value outside the
 * range is clamped (the controller already saturates; this is a last guard, counted in
 * mec_hal_stats). Returns MEC_HAL_OK, MEC_ERR_HAL_NOT_ARMED (outputs stay off), MEC_ERR_HAL_ARG
 * (duty NULL). ISR: yes. O(1).
 */
int32_t mec_hal_motors_set(const int32_t duty_q16[MEC_HAL_MOTORS]);

/* ---- encoders -------------------------------------------------------------------------- */

/*
 * Raw counter values of the four encoders, wheel order. All four wrap at the same width,
 * mec_hal_encoder_bits() (16 or 32): a board whose counters have mixed widths reports the
 * smallest and masks the wider ones to it, so the core's wrap arithmetic holds for all.
 * Cannot fail (counts non-NULL). ISR: yes. O(1).
 */
void mec_hal_encoders_read(uint32_t counts[MEC_HAL_MOTORS]);
uint32_t mec_hal_encoder_bits(void);

/* ---- serial (MAVLink) ------------------------------------------------------------------ */

/*
 * Queues len bytes for transmission, all or none. Returns len, MEC_ERR_HAL_BUSY (not enough
 * room: nothing queued), MEC_ERR_HAL_ARG (data NULL with len > 0), MEC_ERR_HAL_TIMEOUT (a
 * board that sends without a queue found the transmitter stuck). ISR: no. O(len).
 */
int32_t mec_hal_serial_write(const uint8_t *data, uint32_t len);

/* Copies up to cap received bytes into data. Returns the number copied (0: none), or
 * MEC_ERR_HAL_ARG (data NULL with cap > 0). Bytes lost to a full receive buffer are counted in
 * mec_hal_stats where the board can see them (a DMA ring overrun cannot be seen: the frame
 * CRC of the protocol catches it). ISR: no. O(cap). */
int32_t mec_hal_serial_read(uint8_t *data, uint32_t cap);

/* ---- CAN ------------------------------------------------------------------------------- */

typedef struct mec_hal_can_frame {
    uint32_t id;          /* 29-bit extended identifier */
    uint8_t len;          /* 0 .. 8 */
    uint8_t data[MEC_HAL_CAN_DLC_MAX];
} mec_hal_can_frame_t;

/*
 * Accepts, from now on, only the frames whose identifier carries node_id (1 .. 127) in the
 * field given by the board's CAN id layout (hardware filters), plus broadcasts (node 0).
 * Returns MEC_HAL_OK, MEC_ERR_HAL_ARG, MEC_ERR_HAL_ABSENT. ISR: no.
 */
int32_t mec_hal_can_set_node(uint8_t node_id);

/* Returns MEC_HAL_OK (queued), MEC_ERR_HAL_BUSY (all mailboxes full), MEC_ERR_HAL_ARG
 * (len > 8 or id above 29 bits), MEC_ERR_HAL_ABSENT. ISR: no. */
int32_t mec_hal_can_send(const mec_hal_can_frame_t *frame);

/* Returns 1 with *frame filled, 0 when nothing was received, MEC_ERR_HAL_ABSENT. ISR: no. */
int32_t mec_hal_can_receive(mec_hal_can_frame_t *frame);

/* ---- raw flash for the parameter storage ----------------------------------------------- */

/*
 * Two sectors, 0 and 1, reserved for firmware/storage/. Offsets are bytes from the sector's
 * start. Erased flash reads as 0xFF bytes. Programming can only clear bits; a word is
 * programmed once between erases. A power loss during program leaves the words before it
 * programmed, the word being programmed undefined, the rest erased; during erase it leaves
 * the sector undefined. The storage format (firmware/storage/) relies on exactly this.
 * Motors must be disarmed: an erase stalls execution from flash for up to
 * mec_hal_flash_erase_max_ms() (the board kicks the watchdog before it).
 */
uint32_t mec_hal_flash_sector_size(void);          /* bytes, the same for both sectors */
uint32_t mec_hal_flash_erase_max_ms(void);

/* Returns MEC_HAL_OK, MEC_ERR_HAL_ARG (sector > 1), MEC_ERR_HAL_BUSY (motors armed: refused),
 * MEC_ERR_HAL_FLASH_ERASE. ISR: no. */
int32_t mec_hal_flash_erase(uint32_t sector);

/*
 * Programs n_words words at offset (a multiple of MEC_HAL_FLASH_WORD) and verifies them.
 * Returns MEC_HAL_OK, MEC_ERR_HAL_ARG (sector, range or NULL), MEC_ERR_HAL_FLASH_ALIGN,
 * MEC_ERR_HAL_FLASH_PROGRAM. ISR: no. O(n_words).
 */
int32_t mec_hal_flash_program(uint32_t sector, uint32_t offset, const uint32_t *words, uint32_t n_words);

/* Copies len bytes. Returns MEC_HAL_OK or MEC_ERR_HAL_ARG (sector, range or NULL). ISR: yes. */
int32_t mec_hal_flash_read(uint32_t sector, uint32_t offset, void *dst, uint32_t len);

/* ---- watchdog -------------------------------------------------------------------------- */

/* Starts the independent watchdog with the board's timeout (cannot be stopped again). */
void mec_hal_watchdog_start(void);
/* Reloads it. Call from the main loop only, so that a stuck loop resets the chip. ISR: no. */
void mec_hal_watchdog_kick(void);

/* ---- fault record ---------------------------------------------------------------------- */

/* What ended the previous boot (kept in RAM that survives a reset, checked by a CRC). */
enum mec_hal_fault_kind {
    MEC_HAL_FAULT_NONE = 0,
    MEC_HAL_FAULT_HARD = 1,       /* HardFault */
    MEC_HAL_FAULT_MEM = 2,        /* MemManage */
    MEC_HAL_FAULT_BUS = 3,        /* BusFault */
    MEC_HAL_FAULT_USAGE = 4,      /* UsageFault */
    MEC_HAL_FAULT_WATCHDOG = 5,   /* reset by the independent watchdog */
    MEC_HAL_FAULT_SOFTWARE = 6,   /* mec_hal_fault_raise */
    MEC_HAL_FAULT_CLOCK = 7       /* crystal or PLL did not start: running on the internal clock */
};

typedef struct mec_hal_fault_record {
    uint32_t kind;        /* enum mec_hal_fault_kind */
    uint32_t code;        /* SOFTWARE: the caller's code, or 0x1000 + exception number for an
                           * unexpected interrupt; CPU faults: the CFSR register */
    uint32_t pc;          /* stacked program counter (0 when not a CPU fault) */
    uint32_t lr;          /* stacked link register */
    uint32_t addr;        /* fault address register (MMFAR or BFAR when valid), else 0 */
    uint32_t boot_count;  /* boots since the record was last cleared by a power-on */
} mec_hal_fault_record_t;

/* The record of the previous boot (kind NONE after a clean power-on). Cannot fail. */
void mec_hal_fault_last(mec_hal_fault_record_t *rec);

/* Disarms, records kind SOFTWARE with code, and resets the chip. Does not return. */
void mec_hal_fault_raise(uint32_t code);

/* True while a fault of this boot latches the motors off (clock fault, for example). */
bool mec_hal_fault_latched(void);

/* ---- counters -------------------------------------------------------------------------- */

/* Monotonic counters since boot, for telemetry. */
typedef struct mec_hal_stats {
    uint32_t duty_clamped;       /* mec_hal_motors_set values outside +-MEC_HAL_DUTY_FULL */
    uint32_t serial_rx_dropped;  /* received bytes lost to a full buffer */
    uint32_t can_rx_dropped;     /* frames lost to a full FIFO */
    uint32_t tick_overruns;      /* control ticks started before the previous one ended */
} mec_hal_stats_t;

void mec_hal_stats(mec_hal_stats_t *stats);

#ifdef __cplusplus
}
#endif

#endif /* MEC_HAL_H */
