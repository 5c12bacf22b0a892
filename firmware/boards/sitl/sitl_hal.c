/*
 * sitl_hal.c - mec_hal.h for a Linux process (see sitl_hal.h).
 */
#define _DEFAULT_SOURCE 1
#include "sitl_hal.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

enum { RX_CAP = 65536, FLASH_SECTOR = 16384 };

static sitl_hal_config_t g_cfg;
static plant_t *g_plant;
static uint64_t g_time_us;
static int g_armed;
static int32_t g_duty[MEC_HAL_MOTORS];
static mec_hal_stats_t g_stats;
static int g_listen = -1;
static int g_client = -1;
static int g_udp = -1;
static struct sockaddr_in g_udp_peer;
static int g_udp_have_peer;
static uint8_t g_rx[RX_CAP];
static uint32_t g_rx_head;
static uint32_t g_rx_len;
static uint8_t g_flash[MEC_HAL_FLASH_SECTORS][FLASH_SECTOR];
static int g_flash_fd = -1;
static uint64_t g_flash_ops;
static uint64_t g_flash_cut;
static int32_t g_enc_offset[MEC_HAL_MOTORS];
static int g_stalled[MEC_HAL_MOTORS];
static double g_supply_scale = 1.0;

/* ---- sockets ------------------------------------------------------------------------------ */

static int nonblocking(int fd)
{
    const int fl = fcntl(fd, F_GETFL, 0);
    return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

static int bind_local(int type, uint16_t port)
{
    struct sockaddr_in a;
    const int one = 1;
    const int fd = socket(AF_INET, type, 0);
    if (fd < 0) {
        return -1;
    }
    (void)setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (const struct sockaddr *)&a, sizeof a) != 0 || nonblocking(fd) != 0 ||
        (type == SOCK_STREAM && listen(fd, 8) != 0)) {
        (void)close(fd);
        return -1;
    }
    return fd;
}

int sitl_hal_init(const sitl_hal_config_t *cfg, plant_t *plant)
{
    g_cfg = *cfg;
    g_plant = plant;
    g_time_us = 0u;
    g_armed = 0;
    memset(g_duty, 0, sizeof g_duty);
    memset(g_flash, 0xFF, sizeof g_flash);
    memset(g_enc_offset, 0, sizeof g_enc_offset);
    memset(g_stalled, 0, sizeof g_stalled);
    g_supply_scale = 1.0;
    if (cfg->tcp_port != 0u) {
        g_listen = bind_local(SOCK_STREAM, cfg->tcp_port);
        if (g_listen < 0) {
            fprintf(stderr, "mecanum-sitl: cannot listen on tcp:127.0.0.1:%u: %s\n", (unsigned)cfg->tcp_port,
                    strerror(errno));
            return -1;
        }
    }
    if (cfg->udp_port != 0u) {
        g_udp = bind_local(SOCK_DGRAM, cfg->udp_port);
        if (g_udp < 0) {
            fprintf(stderr, "mecanum-sitl: cannot bind udp:127.0.0.1:%u: %s\n", (unsigned)cfg->udp_port,
                    strerror(errno));
            return -1;
        }
    }
    return 0;
}

void sitl_hal_close(void)
{
    if (g_client >= 0) {
        (void)close(g_client);
    }
    if (g_listen >= 0) {
        (void)close(g_listen);
    }
    if (g_udp >= 0) {
        (void)close(g_udp);
    }
    g_client = g_listen = g_udp = -1;
    if (g_flash_fd >= 0) {
        (void)close(g_flash_fd);
        g_flash_fd = -1;
    }
}

/* ---- emulated flash file and fault injection ------------------------------------------- */

int sitl_hal_flash_open(const char *path)
{
    const ssize_t want = (ssize_t)sizeof g_flash;
    ssize_t got;
    const int fd = open(path, O_RDWR | O_CREAT, 0644);
    if (fd < 0) {
        fprintf(stderr, "mecanum-sitl: cannot open the flash file %s: %s\n", path, strerror(errno));
        return -1;
    }
    got = pread(fd, g_flash, sizeof g_flash, 0);
    if (got == 0) {
        memset(g_flash, 0xFF, sizeof g_flash);
        if (pwrite(fd, g_flash, sizeof g_flash, 0) != want) {
            fprintf(stderr, "mecanum-sitl: cannot write the flash file %s: %s\n", path, strerror(errno));
            (void)close(fd);
            return -1;
        }
    } else if (got != want || lseek(fd, 0, SEEK_END) != (off_t)want) {
        fprintf(stderr, "mecanum-sitl: the flash file %s is not a flash image (%ld bytes, expected %ld)\n", path,
                (long)lseek(fd, 0, SEEK_END), (long)want);
        (void)close(fd);
        return -1;
    }
    g_flash_fd = fd;
    return 0;
}

void sitl_hal_flash_cut_at(uint64_t op)
{
    g_flash_cut = op;
}

uint64_t sitl_hal_flash_ops(void)
{
    return g_flash_ops;
}

static void flash_persist(uint32_t sector, uint32_t offset, uint32_t len)
{
    if (g_flash_fd >= 0 && len > 0u) {
        const off_t at = (off_t)sector * (off_t)FLASH_SECTOR + (off_t)offset;
        if (pwrite(g_flash_fd, &g_flash[sector][offset], len, at) != (ssize_t)len) {
            fprintf(stderr, "mecanum-sitl: flash file write failed: %s\n", strerror(errno));
        }
    }
}

/* 1 when this operation is the one the power loss interrupts. */
static int flash_op_cut(void)
{
    g_flash_ops++;
    return g_flash_cut != 0u && g_flash_ops == g_flash_cut;
}

static void power_lost(const char *what, uint32_t sector, uint32_t offset)
{
    fprintf(stderr, "mecanum-sitl: power lost during flash %s (operation %llu, sector %lu offset %lu)\n", what,
            (unsigned long long)g_flash_ops, (unsigned long)sector, (unsigned long)offset);
    _exit(SITL_EXIT_POWER_LOST);
}

int sitl_hal_fault_encoder_jump(uint32_t wheel, int32_t counts)
{
    if (wheel >= (uint32_t)MEC_HAL_MOTORS) {
        return -1;
    }
    g_enc_offset[wheel] = (int32_t)((uint32_t)g_enc_offset[wheel] + (uint32_t)counts);
    return 0;
}

int sitl_hal_fault_motor_stall(uint32_t wheel, int stalled)
{
    if (wheel >= (uint32_t)MEC_HAL_MOTORS) {
        return -1;
    }
    g_stalled[wheel] = stalled != 0;
    return 0;
}

int sitl_hal_fault_supply_scale(double scale)
{
    if (!(scale >= 0.0 && scale <= 1.0)) {
        return -1;
    }
    g_supply_scale = scale;
    return 0;
}

int sitl_hal_client_connected(void)
{
    return g_client >= 0;
}

static void rx_push(const uint8_t *d, size_t n)
{
    size_t i;
    for (i = 0u; i < n; ++i) {
        if (g_rx_len >= (uint32_t)RX_CAP) {
            g_stats.serial_rx_dropped++;
            continue;
        }
        g_rx[(g_rx_head + g_rx_len) % (uint32_t)RX_CAP] = d[i];
        g_rx_len++;
    }
}

void sitl_hal_poll_io(void)
{
    uint8_t buf[4096];
    /* One client at a time, as one serial port: a new connection replaces the old. Every
     * waiting connection is taken in this poll, so the newest wins even when a readiness probe
     * and a real client arrived together, and the queue never fills. */
    while (g_listen >= 0) {
        const int c = accept(g_listen, NULL, NULL);
        if (c < 0) {
            break;
        }
        const int one = 1;
        if (g_client >= 0) {
            (void)close(g_client);
        }
        (void)nonblocking(c);
        (void)setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        g_client = c;
    }
    while (g_client >= 0) {
        const ssize_t n = recv(g_client, buf, sizeof buf, 0);
        if (n > 0) {
            rx_push(buf, (size_t)n);
        } else if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
            (void)close(g_client);
            g_client = -1;
        } else {
            break;
        }
    }
    while (g_udp >= 0) {
        struct sockaddr_in from;
        socklen_t len = sizeof from;
        const ssize_t n = recvfrom(g_udp, buf, sizeof buf, 0, (struct sockaddr *)&from, &len);
        if (n <= 0) {
            break;
        }
        g_udp_peer = from;
        g_udp_have_peer = 1;
        rx_push(buf, (size_t)n);
    }
}

/* ---- mec_hal.h ---------------------------------------------------------------------------- */

uint64_t mec_hal_time_us(void)
{
    return g_time_us;
}

int32_t mec_hal_motors_arm(void)
{
    g_armed = 1;
    return MEC_HAL_OK;
}

void mec_hal_motors_disarm(void)
{
    g_armed = 0;
    memset(g_duty, 0, sizeof g_duty);
}

bool mec_hal_motors_armed(void)
{
    return g_armed != 0;
}

int32_t mec_hal_motors_set(const int32_t duty_q16[MEC_HAL_MOTORS])
{
    int i;
    if (duty_q16 == NULL) {
        return MEC_ERR_HAL_ARG;
    }
    if (!g_armed) {
        return MEC_ERR_HAL_NOT_ARMED;
    }
    for (i = 0; i < MEC_HAL_MOTORS; ++i) {
        int32_t d = duty_q16[i];
        if (d > MEC_HAL_DUTY_FULL || d < -MEC_HAL_DUTY_FULL) {
            g_stats.duty_clamped++;
            d = d > 0 ? MEC_HAL_DUTY_FULL : -MEC_HAL_DUTY_FULL;
        }
        g_duty[i] = d;
    }
    return MEC_HAL_OK;
}

void mec_hal_encoders_read(uint32_t counts[MEC_HAL_MOTORS])
{
    int i;
    plant_counts(g_plant, counts);
    for (i = 0; i < MEC_HAL_MOTORS; ++i) {
        uint32_t c = counts[i] + (uint32_t)g_enc_offset[i];
        counts[i] = g_plant->cfg.counter_bits == 16u ? (c & 0xFFFFu) : c;
    }
}

uint32_t mec_hal_encoder_bits(void)
{
    return g_plant->cfg.counter_bits;
}

void sitl_hal_advance(void)
{
    double volt[MEC_HAL_MOTORS];
    int i;
    for (i = 0; i < MEC_HAL_MOTORS; ++i) {
        /* A stalled motor's driver holds 0 V; a sagging supply scales what every duty gives. */
        volt[i] = g_armed && !g_stalled[i]
                      ? g_supply_scale * g_plant->cfg.supply_v * (double)g_duty[i] / (double)MEC_HAL_DUTY_FULL
                      : 0.0;
    }
    (void)plant_step(g_plant, volt);
    g_time_us += g_cfg.period_us;
}

int32_t mec_hal_serial_write(const uint8_t *data, uint32_t len)
{
    if (data == NULL && len > 0u) {
        return MEC_ERR_HAL_ARG;
    }
    if (g_client >= 0) {
        size_t off = 0u;
        uint32_t waits = 0u;
        while (off < len) {
            const ssize_t n = send(g_client, data + off, len - off, MSG_NOSIGNAL);
            if (n > 0) {
                off += (size_t)n;
            } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) && waits < 20000u) {
                /* A slow reader: wait for the socket rather than corrupt a frame; a reader that
                 * takes nothing for 2 s is gone and is disconnected. */
                usleep(100);
                ++waits;
            } else {
                (void)close(g_client);
                g_client = -1;
                break;
            }
        }
    }
    if (g_udp >= 0 && g_udp_have_peer) {
        (void)sendto(g_udp, data, len, 0, (const struct sockaddr *)&g_udp_peer, sizeof g_udp_peer);
    }
    return (int32_t)len;
}

int32_t mec_hal_serial_read(uint8_t *data, uint32_t cap)
{
    uint32_t n = 0u;
    while (n < cap && g_rx_len > 0u) {
        data[n++] = g_rx[g_rx_head];
        g_rx_head = (g_rx_head + 1u) % (uint32_t)RX_CAP;
        g_rx_len--;
    }
    return (int32_t)n;
}

int32_t mec_hal_can_set_node(uint8_t node_id)
{
    (void)node_id;
    return MEC_ERR_HAL_ABSENT;
}

int32_t mec_hal_can_send(const mec_hal_can_frame_t *frame)
{
    (void)frame;
    return MEC_ERR_HAL_ABSENT;
}

int32_t mec_hal_can_receive(mec_hal_can_frame_t *frame)
{
    (void)frame;
    return MEC_ERR_HAL_ABSENT;
}

uint32_t mec_hal_flash_sector_size(void)
{
    return (uint32_t)FLASH_SECTOR;
}

uint32_t mec_hal_flash_erase_max_ms(void)
{
    return 0u;
}

int32_t mec_hal_flash_erase(uint32_t sector)
{
    if (sector >= (uint32_t)MEC_HAL_FLASH_SECTORS) {
        return MEC_ERR_HAL_ARG;
    }
    if (flash_op_cut()) {
        memset(g_flash[sector], 0xFF, (size_t)FLASH_SECTOR / 2u);
        flash_persist(sector, 0u, (uint32_t)FLASH_SECTOR);
        power_lost("erase", sector, 0u);
    }
    memset(g_flash[sector], 0xFF, sizeof g_flash[sector]);
    flash_persist(sector, 0u, (uint32_t)FLASH_SECTOR);
    return MEC_HAL_OK;
}

int32_t mec_hal_flash_program(uint32_t sector, uint32_t offset, const uint32_t *words, uint32_t n_words)
{
    uint32_t i;
    if (sector >= (uint32_t)MEC_HAL_FLASH_SECTORS || words == NULL ||
        (uint64_t)offset + (uint64_t)n_words * 4u > (uint64_t)FLASH_SECTOR) {
        return MEC_ERR_HAL_ARG;
    }
    if (offset % (uint32_t)MEC_HAL_FLASH_WORD != 0u) {
        return MEC_ERR_HAL_FLASH_ALIGN;
    }
    if (flash_op_cut()) {
        const uint32_t half = n_words / 2u;
        for (i = 0u; i <= half && i < n_words; ++i) {
            uint32_t old;
            uint32_t now;
            memcpy(&old, &g_flash[sector][offset + 4u * i], 4u);
            /* The word being programmed when the power goes has only some of its bits cleared. */
            now = i < half ? (old & words[i]) : (old & (words[i] | 0xFFFF0000u));
            memcpy(&g_flash[sector][offset + 4u * i], &now, 4u);
        }
        flash_persist(sector, offset, 4u * n_words);
        power_lost("program", sector, offset);
    }
    for (i = 0u; i < n_words; ++i) {
        uint32_t old;
        uint32_t now;
        memcpy(&old, &g_flash[sector][offset + 4u * i], 4u);
        now = old & words[i]; /* programming only clears bits */
        memcpy(&g_flash[sector][offset + 4u * i], &now, 4u);
        if (now != words[i]) {
            flash_persist(sector, offset, 4u * (i + 1u));
            return MEC_ERR_HAL_FLASH_PROGRAM;
        }
    }
    flash_persist(sector, offset, 4u * n_words);
    return MEC_HAL_OK;
}

int32_t mec_hal_flash_read(uint32_t sector, uint32_t offset, void *dst, uint32_t len)
{
    if (sector >= (uint32_t)MEC_HAL_FLASH_SECTORS || dst == NULL || (uint64_t)offset + len > (uint64_t)FLASH_SECTOR) {
        return MEC_ERR_HAL_ARG;
    }
    memcpy(dst, &g_flash[sector][offset], len);
    return MEC_HAL_OK;
}

void mec_hal_watchdog_start(void)
{
}

void mec_hal_watchdog_kick(void)
{
}

void mec_hal_fault_last(mec_hal_fault_record_t *rec)
{
    if (rec != NULL) {
        memset(rec, 0, sizeof *rec);
    }
}

void mec_hal_fault_raise(uint32_t code)
{
    fprintf(stderr, "mecanum-sitl: software fault %lu\n", (unsigned long)code);
    _exit(3);
}

bool mec_hal_fault_latched(void)
{
    return false;
}

void mec_hal_stats(mec_hal_stats_t *stats)
{
    if (stats != NULL) {
        *stats = g_stats;
    }
}
