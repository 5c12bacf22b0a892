/*
 * sitl_slcan.h - SITL's CAN bus: an slcan (Lawicel ASCII) adapter served over TCP, and SocketCAN
 * where the platform has it. Host code (POSIX), SITL only: nothing of it is in the robot's image.
 *
 * ---- The slcan line parser (sitl_slcan_t) ----------------------------------------------------
 * One adapter as python-can's `slcan` interface (4.6) and Linux's slcand expect it. Lines end with
 * CR (LF is taken as a CR too). Answers: CR for a command done, BEL for a refused one.
 *   O        open the channel (normal mode)          L   open listen-only (sending refused)
 *   C        close the channel                        (empty line)  CR, nothing done
 *   Sn       bitrate n = 0 .. 9 (python-can's table; S9 is its 83.3 kbit/s), channel closed only
 *   sXXYY    BTR0/BTR1 register pair, channel closed only
 *   V        "V0101" + CR (hardware 01, software 01: python-can reads two decimal pairs)
 *   v        "v0101" + CR          N  "NSITL" + CR (serial number)
 *   F        "F00" + CR (status flags: none)       Z0/Z1  timestamps: only Z0 accepted
 *   Tiiiiiiiildd..  extended data frame: 8 hex digits of identifier (<= 0x1FFFFFFF), one digit
 *            of length 0 .. 8, two hex digits per byte, exactly; answered "Z" + CR, the frame
 *            handed to on_frame. Needs the channel open in normal mode.
 *   tiiildd.., riiil, Riiiiiiiil  standard data and remote frames: answered "z"/"Z" + CR and
 *            counted in ignored; the robot listens to extended data frames only.
 * Everything else (an unknown command, a wrong length, a bad hex digit, a frame while closed,
 * a CAN FD frame 'd' 'D' 'b' 'B', a line longer than SITL_SLCAN_LINE_MAX) is answered with BEL
 * and counted in bad_lines. Bytes may arrive split anywhere: a line is assembled across
 * sitl_slcan_feed calls and nothing is lost. The robot's frames go out as
 * "T" + id + length + data + CR (sitl_slcan_encode), only while the channel is open.
 * Not reentrant; no allocation; O(bytes) per call.
 *
 * ---- The TCP bus (sitl_slcan_bus_t) ----------------------------------------------------------
 * Listens on 127.0.0.1:port (python-can: interface "slcan", channel "socket://127.0.0.1:PORT",
 * through pyserial's URL handler). Up to SITL_SLCAN_CLIENTS connections at once, each one its
 * own adapter on the same bus: a frame one client sends reaches the robot and every other open
 * client (so python-can's logger sees the host's frames as well as the robot's), and the robot's
 * frames reach every open client. A new connection starts closed, as an adapter just plugged in.
 * A bus that was never opened must have listen_fd -1 (then poll, send and close do nothing).
 *
 * ---- SocketCAN (sitl_socketcan_*) -----------------------------------------------------------
 * A CAN_RAW socket bound to a named interface (vcan0, can0), extended frames only, with
 * loopback of other sockets' frames as the kernel does. Built on Linux only; elsewhere open
 * fails with SITL_CAN_ERR_ABSENT.
 */
#ifndef SITL_SLCAN_H
#define SITL_SLCAN_H

#include <stddef.h>
#include <stdint.h>

#include "mec_link.h"

enum {
    SITL_SLCAN_LINE_MAX = 32,   /* longest accepted line without its CR ('T' frame: 26) */
    SITL_SLCAN_CLIENTS = 4
};

/* Stable error codes of the bus functions. */
enum {
    SITL_CAN_OK = 0,
    SITL_CAN_ERR_ARG = -1,       /* NULL, bad port or interface name */
    SITL_CAN_ERR_SOCKET = -2,    /* socket, bind or listen refused (port in use, ...) */
    SITL_CAN_ERR_ABSENT = -3,    /* no such CAN interface, or no SocketCAN on this platform */
    SITL_CAN_ERR_CLOSED = -4     /* the channel is closed: nothing sent */
};

/* Receives one extended data frame from the adapter. */
typedef void (*sitl_slcan_frame_fn)(void *ctx, const mec_can_frame_t *frame);
/* Writes answer bytes back to the adapter's host. */
typedef void (*sitl_slcan_write_fn)(void *ctx, const uint8_t *bytes, size_t n);

typedef struct sitl_slcan {
    sitl_slcan_frame_fn on_frame;
    sitl_slcan_write_fn write;
    void *ctx;
    char line[SITL_SLCAN_LINE_MAX];
    size_t len;
    int overlong;               /* the current line exceeded the buffer: refused at its CR */
    int open;                   /* 0 closed, 1 normal, 2 listen-only */
    int bitrate_code;           /* the last S<n>, -1 none */
    uint32_t frames_rx;         /* monotonic counters */
    uint32_t frames_tx;
    uint32_t ignored;
    uint32_t bad_lines;
} sitl_slcan_t;

/* Sets up *s, closed. on_frame and write must not be NULL. Returns SITL_CAN_OK or _ERR_ARG. */
int sitl_slcan_init(sitl_slcan_t *s, sitl_slcan_frame_fn on_frame, sitl_slcan_write_fn write, void *ctx);

/* Feeds n received bytes; complete lines are executed in order. Cannot fail. */
void sitl_slcan_feed(sitl_slcan_t *s, const uint8_t *bytes, size_t n);

/* The line of an extended data frame: "T" id(8) len(1) data(2 len) CR into out; returns its
 * length (11 .. 27), or 0 for a frame with len > 8 or id above 29 bits. */
size_t sitl_slcan_encode(const mec_can_frame_t *f, char out[SITL_SLCAN_LINE_MAX]);

/* Sends f to the adapter's host when the channel is open: SITL_CAN_OK, else _ERR_CLOSED or
 * _ERR_ARG (a frame sitl_slcan_encode refuses). */
int sitl_slcan_send(sitl_slcan_t *s, const mec_can_frame_t *f);

// ---- the TCP bus ------------------------------------------------------------------------------

typedef struct sitl_slcan_bus sitl_slcan_bus_t;
typedef struct sitl_slcan_client {
    sitl_slcan_bus_t *bus;
    int fd;                      /* -1: free */
    sitl_slcan_t slcan;
} sitl_slcan_client_t;

struct sitl_slcan_bus {
    int listen_fd;
    sitl_slcan_frame_fn to_robot;
    void *ctx;
    sitl_slcan_client_t client[SITL_SLCAN_CLIENTS];
    uint32_t refused_clients;   /* connections refused: all slots taken */
    uint32_t tx_dropped;        /* lines a slow or gone client did not take */
};

/* Listens on 127.0.0.1:port (1 .. 65535); frames from the clients go to to_robot(ctx, frame).
 * Returns SITL_CAN_OK, _ERR_ARG or _ERR_SOCKET. */
int sitl_slcan_bus_open(sitl_slcan_bus_t *b, uint16_t port, sitl_slcan_frame_fn to_robot, void *ctx);

/* Accepts new clients and reads what arrived (non-blocking). Cannot fail: a client whose
 * connection fails is closed. */
void sitl_slcan_bus_poll(sitl_slcan_bus_t *b);

/* A frame of the robot, to every open client. Returns the number of clients it went to. */
int sitl_slcan_bus_send(sitl_slcan_bus_t *b, const mec_can_frame_t *f);

void sitl_slcan_bus_close(sitl_slcan_bus_t *b);

// ---- SocketCAN --------------------------------------------------------------------------------

typedef struct sitl_socketcan {
    int fd;
    uint32_t ignored;           /* standard, remote, error or FD frames received */
} sitl_socketcan_t;

/* Opens a CAN_RAW socket on interface ifname. Returns SITL_CAN_OK, _ERR_ARG (name empty or too
 * long), _ERR_ABSENT (no such interface, or no SocketCAN here) or _ERR_SOCKET. */
int sitl_socketcan_open(sitl_socketcan_t *c, const char *ifname);

/* Reads the frames waiting (non-blocking), each extended data frame to on_frame(ctx, frame). */
void sitl_socketcan_poll(sitl_socketcan_t *c, sitl_slcan_frame_fn on_frame, void *ctx);

/* Sends one extended frame: SITL_CAN_OK or _ERR_SOCKET (interface down, queue full). */
int sitl_socketcan_send(sitl_socketcan_t *c, const mec_can_frame_t *f);

void sitl_socketcan_close(sitl_socketcan_t *c);

#endif /* SITL_SLCAN_H */
