/*
 * sitl_slcan.c - SITL's CAN bus: slcan over TCP and SocketCAN (contract in sitl_slcan.h).
 */
#define _POSIX_C_SOURCE 200809L
#include "sitl_slcan.h"

#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#ifdef __linux__
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#endif

// ---- the line parser --------------------------------------------------------------------------

static const uint8_t OK_BYTES[1] = {'\r'};
static const uint8_t BEL_BYTES[1] = {'\a'};

static void answer(sitl_slcan_t *s, const char *text)
{
    s->write(s->ctx, (const uint8_t *)text, strlen(text));
}

static void refuse(sitl_slcan_t *s)
{
    s->bad_lines++;
    s->write(s->ctx, BEL_BYTES, sizeof BEL_BYTES);
}

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    return -1;
}

/* n hex digits at p -> *out. Returns 0, or -1 for a character that is not one. */
static int hex_value(const char *p, size_t n, uint32_t *out)
{
    uint32_t v = 0u;
    size_t i;
    for (i = 0u; i < n; ++i) {
        const int d = hex_digit(p[i]);
        if (d < 0) {
            return -1;
        }
        v = (v << 4) | (uint32_t)d;
    }
    *out = v;
    return 0;
}

/* A frame line of id_digits identifier digits; data frames carry their bytes. Returns 0 with *f
 * filled, or -1 when the line is malformed. */
static int parse_frame(const char *line, size_t len, size_t id_digits, int remote, mec_can_frame_t *f)
{
    uint32_t id = 0u;
    uint32_t dlc = 0u;
    size_t i;
    if (len < 2u + id_digits || hex_value(&line[1], id_digits, &id) != 0 ||
        hex_value(&line[1u + id_digits], 1u, &dlc) != 0 || dlc > 8u) {
        return -1;
    }
    if (len != 2u + id_digits + (remote ? 0u : 2u * (size_t)dlc)) {
        return -1;
    }
    if (id > (id_digits == 8u ? 0x1FFFFFFFu : 0x7FFu)) {
        return -1;
    }
    memset(f, 0, sizeof *f);
    f->id = id;
    f->len = (uint8_t)dlc;
    for (i = 0u; !remote && i < (size_t)dlc; ++i) {
        uint32_t b = 0u;
        if (hex_value(&line[2u + id_digits + 2u * i], 2u, &b) != 0) {
            return -1;
        }
        f->data[i] = (uint8_t)b;
    }
    return 0;
}

static void execute(sitl_slcan_t *s, const char *line, size_t len)
{
    mec_can_frame_t f;
    if (len == 0u) {
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    }
    switch (line[0]) {
    case 'O':
    case 'L':
        if (len != 1u) {
            refuse(s);
            return;
        }
        s->open = line[0] == 'O' ? 1 : 2;
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    case 'C':
        if (len != 1u) {
            refuse(s);
            return;
        }
        s->open = 0;
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    case 'S':
        if (len != 2u || s->open != 0 || line[1] < '0' || line[1] > '9') {
            refuse(s);
            return;
        }
        s->bitrate_code = line[1] - '0';
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    case 's': {
        uint32_t btr = 0u;
        if (len != 5u || s->open != 0 || hex_value(&line[1], 4u, &btr) != 0) {
            refuse(s);
            return;
        }
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    }
    case 'V':
    case 'v':
    case 'N':
    case 'F':
        if (len != 1u) {
            refuse(s);
            return;
        }
        answer(s, line[0] == 'V' ? "V0101\r" : (line[0] == 'v' ? "v0101\r" : (line[0] == 'N' ? "NSITL\r" : "F00\r")));
        return;
    case 'Z':
        if (len != 2u || line[1] != '0') {
            refuse(s); /* no timestamps: the host stamps the frames it receives */
            return;
        }
        s->write(s->ctx, OK_BYTES, sizeof OK_BYTES);
        return;
    case 'T':
        if (s->open != 1 || parse_frame(line, len, 8u, 0, &f) != 0) {
            refuse(s);
            return;
        }
        s->frames_rx++;
        answer(s, "Z\r");
        s->on_frame(s->ctx, &f);
        return;
    case 't':
    case 'r':
    case 'R':
        if (s->open != 1 || parse_frame(line, len, line[0] == 'R' ? 8u : 3u, line[0] != 't', &f) != 0) {
            refuse(s);
            return;
        }
        s->ignored++;
        answer(s, line[0] == 'R' ? "Z\r" : "z\r");
        return;
    default:
        refuse(s);
        return;
    }
}

int sitl_slcan_init(sitl_slcan_t *s, sitl_slcan_frame_fn on_frame, sitl_slcan_write_fn write, void *ctx)
{
    if (s == NULL || on_frame == NULL || write == NULL) {
        return SITL_CAN_ERR_ARG;
    }
    memset(s, 0, sizeof *s);
    s->on_frame = on_frame;
    s->write = write;
    s->ctx = ctx;
    s->bitrate_code = -1;
    return SITL_CAN_OK;
}

void sitl_slcan_feed(sitl_slcan_t *s, const uint8_t *bytes, size_t n)
{
    size_t i;
    if (s == NULL || bytes == NULL) {
        return;
    }
    for (i = 0u; i < n; ++i) {
        const char c = (char)bytes[i];
        if (c == '\r' || c == '\n') {
            if (s->overlong) {
                refuse(s);
            } else {
                execute(s, s->line, s->len);
            }
            s->len = 0u;
            s->overlong = 0;
        } else if (s->len < sizeof s->line) {
            s->line[s->len++] = c;
        } else {
            s->overlong = 1;
        }
    }
}

size_t sitl_slcan_encode(const mec_can_frame_t *f, char out[SITL_SLCAN_LINE_MAX])
{
    static const char digits[] = "0123456789ABCDEF";
    size_t n = 0u;
    uint32_t i;
    if (f == NULL || f->len > 8u || f->id > 0x1FFFFFFFu) {
        return 0u;
    }
    out[n++] = 'T';
    for (i = 0u; i < 8u; ++i) {
        out[n++] = digits[(f->id >> (28u - 4u * i)) & 0xFu];
    }
    out[n++] = (char)('0' + f->len);
    for (i = 0u; i < f->len; ++i) {
        out[n++] = digits[f->data[i] >> 4];
        out[n++] = digits[f->data[i] & 0xFu];
    }
    out[n++] = '\r';
    return n;
}

int sitl_slcan_send(sitl_slcan_t *s, const mec_can_frame_t *f)
{
    char line[SITL_SLCAN_LINE_MAX];
    size_t n;
    if (s == NULL) {
        return SITL_CAN_ERR_ARG;
    }
    if (s->open == 0) {
        return SITL_CAN_ERR_CLOSED;
    }
    n = sitl_slcan_encode(f, line);
    if (n == 0u) {
        return SITL_CAN_ERR_ARG;
    }
    s->frames_tx++;
    s->write(s->ctx, (const uint8_t *)line, n);
    return SITL_CAN_OK;
}

// ---- the TCP bus ------------------------------------------------------------------------------

static int nonblocking(int fd)
{
    const int fl = fcntl(fd, F_GETFL, 0);
    return fl < 0 ? -1 : fcntl(fd, F_SETFL, fl | O_NONBLOCK);
}

static void client_drop(sitl_slcan_client_t *c)
{
    if (c->fd >= 0) {
        (void)close(c->fd);
    }
    c->fd = -1;
}

/* Answers and forwarded frames. A client that takes nothing for 0.2 s loses the line (counted):
 * a slow logger must not stall the robot's control loop for long. */
static void client_write(void *ctx, const uint8_t *bytes, size_t n)
{
    sitl_slcan_client_t *c = ctx;
    size_t off = 0u;
    uint32_t waits = 0u;
    while (c->fd >= 0 && off < n) {
        const ssize_t k = send(c->fd, bytes + off, n - off, MSG_NOSIGNAL);
        if (k > 0) {
            off += (size_t)k;
        } else if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) && waits < 2000u) {
            (void)usleep(100);
            ++waits;
        } else if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            c->bus->tx_dropped++;
            return;
        } else {
            client_drop(c);
        }
    }
}

/* A frame from one client: to the robot and to every other open client, as on a bus. */
static void client_frame(void *ctx, const mec_can_frame_t *f)
{
    sitl_slcan_client_t *c = ctx;
    sitl_slcan_bus_t *b = c->bus;
    int k;
    for (k = 0; k < SITL_SLCAN_CLIENTS; ++k) {
        if (&b->client[k] != c && b->client[k].fd >= 0) {
            (void)sitl_slcan_send(&b->client[k].slcan, f);
        }
    }
    b->to_robot(b->ctx, f);
}

int sitl_slcan_bus_open(sitl_slcan_bus_t *b, uint16_t port, sitl_slcan_frame_fn to_robot, void *ctx)
{
    struct sockaddr_in a;
    const int one = 1;
    int fd;
    int k;
    if (b == NULL || to_robot == NULL || port == 0u) {
        return SITL_CAN_ERR_ARG;
    }
    memset(b, 0, sizeof *b);
    b->listen_fd = -1;
    b->to_robot = to_robot;
    b->ctx = ctx;
    for (k = 0; k < SITL_SLCAN_CLIENTS; ++k) {
        b->client[k].fd = -1;
        b->client[k].bus = b;
    }
    fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) {
        return SITL_CAN_ERR_SOCKET;
    }
    (void)setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (const struct sockaddr *)&a, sizeof a) != 0 || nonblocking(fd) != 0 ||
        listen(fd, SITL_SLCAN_CLIENTS) != 0) {
        (void)close(fd);
        return SITL_CAN_ERR_SOCKET;
    }
    b->listen_fd = fd;
    return SITL_CAN_OK;
}

void sitl_slcan_bus_poll(sitl_slcan_bus_t *b)
{
    int k;
    if (b == NULL || b->listen_fd < 0) {
        return;
    }
    for (;;) {
        const int fd = accept(b->listen_fd, NULL, NULL);
        int slot = -1;
        if (fd < 0) {
            break;
        }
        for (k = 0; k < SITL_SLCAN_CLIENTS && slot < 0; ++k) {
            if (b->client[k].fd < 0) {
                slot = k;
            }
        }
        if (slot < 0 || nonblocking(fd) != 0) {
            b->refused_clients++;
            (void)close(fd);
            continue;
        }
        b->client[slot].fd = fd;
        (void)sitl_slcan_init(&b->client[slot].slcan, client_frame, client_write, &b->client[slot]);
    }
    for (k = 0; k < SITL_SLCAN_CLIENTS; ++k) {
        sitl_slcan_client_t *c = &b->client[k];
        while (c->fd >= 0) {
            uint8_t buf[512];
            const ssize_t n = recv(c->fd, buf, sizeof buf, 0);
            if (n > 0) {
                sitl_slcan_feed(&c->slcan, buf, (size_t)n);
            } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
                break;
            } else {
                client_drop(c); /* closed by the host, or failed */
            }
        }
    }
}

int sitl_slcan_bus_send(sitl_slcan_bus_t *b, const mec_can_frame_t *f)
{
    int k;
    int sent = 0;
    if (b == NULL || f == NULL || b->listen_fd < 0) {
        return 0;
    }
    for (k = 0; k < SITL_SLCAN_CLIENTS; ++k) {
        if (b->client[k].fd >= 0 && sitl_slcan_send(&b->client[k].slcan, f) == SITL_CAN_OK) {
            ++sent;
        }
    }
    return sent;
}

void sitl_slcan_bus_close(sitl_slcan_bus_t *b)
{
    int k;
    if (b == NULL || b->listen_fd < 0) {
        return; /* never opened: the client slots hold no descriptors */
    }
    for (k = 0; k < SITL_SLCAN_CLIENTS; ++k) {
        client_drop(&b->client[k]);
    }
    if (b->listen_fd >= 0) {
        (void)close(b->listen_fd);
    }
    b->listen_fd = -1;
}

// ---- SocketCAN --------------------------------------------------------------------------------

#ifdef __linux__

int sitl_socketcan_open(sitl_socketcan_t *c, const char *ifname)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    size_t len;
    int fd;
    if (c == NULL || ifname == NULL) {
        return SITL_CAN_ERR_ARG;
    }
    c->fd = -1;
    c->ignored = 0u;
    len = strlen(ifname);
    if (len == 0u || len >= sizeof ifr.ifr_name) {
        return SITL_CAN_ERR_ARG;
    }
    fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        /* no CAN protocol family in this kernel */
        return errno == EAFNOSUPPORT || errno == EPROTONOSUPPORT ? SITL_CAN_ERR_ABSENT : SITL_CAN_ERR_SOCKET;
    }
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, len);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) != 0) {
        (void)close(fd);
        return SITL_CAN_ERR_ABSENT;
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (const struct sockaddr *)&addr, sizeof addr) != 0 || nonblocking(fd) != 0) {
        (void)close(fd);
        return SITL_CAN_ERR_SOCKET;
    }
    c->fd = fd;
    return SITL_CAN_OK;
}

void sitl_socketcan_poll(sitl_socketcan_t *c, sitl_slcan_frame_fn on_frame, void *ctx)
{
    if (c == NULL || on_frame == NULL) {
        return;
    }
    while (c->fd >= 0) {
        struct can_frame k;
        mec_can_frame_t f;
        const ssize_t n = read(c->fd, &k, sizeof k);
        if (n != (ssize_t)sizeof k) {
            break; /* nothing waiting (EAGAIN) or a short read */
        }
        if ((k.can_id & CAN_EFF_FLAG) == 0u || (k.can_id & (CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u || k.can_dlc > 8u) {
            c->ignored++;
            continue;
        }
        memset(&f, 0, sizeof f);
        f.id = k.can_id & CAN_EFF_MASK;
        f.len = k.can_dlc;
        memcpy(f.data, k.data, f.len);
        on_frame(ctx, &f);
    }
}

int sitl_socketcan_send(sitl_socketcan_t *c, const mec_can_frame_t *f)
{
    struct can_frame k;
    if (c == NULL || f == NULL || c->fd < 0 || f->len > 8u || f->id > CAN_EFF_MASK) {
        return SITL_CAN_ERR_ARG;
    }
    memset(&k, 0, sizeof k);
    k.can_id = f->id | CAN_EFF_FLAG;
    k.can_dlc = f->len;
    memcpy(k.data, f->data, f->len);
    return write(c->fd, &k, sizeof k) == (ssize_t)sizeof k ? SITL_CAN_OK : SITL_CAN_ERR_SOCKET;
}

void sitl_socketcan_close(sitl_socketcan_t *c)
{
    if (c != NULL && c->fd >= 0) {
        (void)close(c->fd);
        c->fd = -1;
    }
}

#else

int sitl_socketcan_open(sitl_socketcan_t *c, const char *ifname)
{
    (void)ifname;
    if (c != NULL) {
        c->fd = -1;
    }
    return SITL_CAN_ERR_ABSENT;
}

void sitl_socketcan_poll(sitl_socketcan_t *c, sitl_slcan_frame_fn on_frame, void *ctx)
{
    (void)c;
    (void)on_frame;
    (void)ctx;
}

int sitl_socketcan_send(sitl_socketcan_t *c, const mec_can_frame_t *f)
{
    (void)c;
    (void)f;
    return SITL_CAN_ERR_ABSENT;
}

void sitl_socketcan_close(sitl_socketcan_t *c)
{
    (void)c;
}

#endif
