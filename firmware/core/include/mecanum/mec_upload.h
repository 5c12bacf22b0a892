/*
 * mec_upload.h - the trajectory upload session, independent of the transport.
 *
 * ---- What travels --------------------------------------------------------------------------
 * A trajectory of N segments is uploaded as N + 1 records of type mec_traj_segment_t, numbered
 * by a sequence number seq: record 0 is the start state (its duration_us must be 0, its end
 * state is the trajectory's start state), records 1 .. N are the segments. The host opens a
 * session with BEGIN (trajectory id, N, CRC-32 over the records), sends the records in a
 * window without waiting for each to be acknowledged, then END. The robot answers with:
 *   ACK     selective acknowledgement: every record below base_seq has arrived, bit i of
 *           received_mask tells whether record base_seq + 1 + i has; the host resends the
 *           others. Sent after every cfg.ack_every new records, when the last missing record
 *           arrives, and in answer to BEGIN, or to END while records are missing.
 *   RESULT  the end of the session: accepted (the trajectory is verified and can be taken),
 *           or rejected with an error code and the first refused record.
 * These map one to one onto MEC_TRAJ_ACK and MEC_TRAJ_RESULT of shared/protocol/; a transport
 * adapter only converts field by field.
 *
 * ---- Rules -----------------------------------------------------------------------------------
 * - A trajectory becomes runnable (READY) only at END, when all records are in, the CRC-32 of
 *   the records matches the one announced at BEGIN, record 0 has duration 0 and the optional
 *   check hook (for instance a wrapper of mec_traj_load) accepts the segments. Anything else
 *   discards the staged records: a damaged record can never run.
 * - Double buffering: two caller-provided buffers. One may hold the trajectory that runs
 *   (ACTIVE, taken with mec_upload_take), the other receives the next upload. A verified
 *   trajectory replaces any older READY one. An upload never writes into an ACTIVE buffer; it
 *   writes into a READY buffer only when the other buffer is ACTIVE (the newer upload then
 *   supersedes the READY trajectory, which the host learns from the BEGIN's ACK).
 * - A BEGIN identical to the open session's (same id, count and CRC) is a retransmission and
 *   keeps the progress; a different BEGIN supersedes the open session, whose records are
 *   discarded. A refused BEGIN changes nothing.
 * - Records of another trajectory id, with seq > N, or without an open session are refused
 *   with a code and change nothing. A duplicate record overwrites the stored copy (the latest
 *   copy is the one the CRC judges).
 * - The session closes with MEC_ERR_PROTO_TIMEOUT when no BEGIN, record or END of it arrives
 *   for cfg.timeout_ms (checked by mec_upload_poll), or with MEC_ERR_PROTO_ABORTED on ABORT.
 * - The last RESULT is remembered: an END repeated after the session closed (the host missed
 *   the RESULT) gets the same RESULT again, as long as no other session has been opened.
 *
 * ---- Contract --------------------------------------------------------------------------------
 * Every function returns MEC_OK or a negative code (mec_status.h and the protocol group
 * below) and fills *reply with what the robot must send back (kind NONE when nothing). None
 * allocates, none blocks, all are O(1) except mec_upload_on_end (O(records), CRC and check
 * hook: not for an interrupt) and mec_upload_init (O(buffer words)). Not reentrant: one
 * session object is driven from one context. Times are a free-running uint32_t millisecond
 * clock; wrap-around is handled.
 */
#ifndef MECANUM_MEC_UPLOAD_H
#define MECANUM_MEC_UPLOAD_H

#include <stdint.h>

#include "mecanum/mec_status.h"
#include "mecanum/mec_traj.h"

#ifdef __cplusplus
extern "C" {
#endif

/*
 * Protocol group of the error codes (-700 ..), in the range mec_status.h reserves for it.
 * Stable numbers, documented for the host in shared/protocol/mecanum.xml (enum MEC_ERROR,
 * value = magnitude); a test checks that the two agree.
 */
enum mec_upload_error {
    MEC_ERR_PROTO_SESSION = -700,    /* no open session with this trajectory id */
    MEC_ERR_PROTO_SEQ = -701,        /* record seq > segment_count of the session */
    MEC_ERR_PROTO_CRC = -702,        /* CRC-32 of the records differs from the BEGIN's */
    MEC_ERR_PROTO_TIMEOUT = -703,    /* nothing of the session for cfg.timeout_ms */
    MEC_ERR_PROTO_ABORTED = -704,    /* ABORT from the host */
    MEC_ERR_PROTO_SUPERSEDED = -705, /* a different BEGIN replaced the session */
    MEC_ERR_PROTO_BUSY = -706,       /* BEGIN with the id of the ACTIVE trajectory */
    MEC_ERR_PROTO_NOT_READY = -707,  /* take: no verified trajectory with this id */
    MEC_ERR_PROTO_HASH = -708,       /* host side: the robot's protocol hash differs */
    MEC_ERR_PROTO_SIGNATURE = -709   /* transport: unsigned, badly signed or replayed message */
};

enum mec_upload_limits {
    MEC_UPLOAD_SLOTS = 2,                  /* two buffers: one runs while the next is staged */
    MEC_UPLOAD_MAX_RECORDS = 65535,        /* seq and base_seq are 16 bits on the wire */
    MEC_UPLOAD_ACK_BITS = 32,              /* width of received_mask */
    MEC_UPLOAD_DETAIL_NONE = 0xFFFF,       /* RESULT.detail when no record is to blame */
    MEC_UPLOAD_RECORD_BYTES = 40           /* wire size of one record */
};

/* Values of RESULT.result: the values of MEC_UPLOAD_RESULT_ACCEPTED / _REJECTED of the
 * dialect (other names, so that a transport can include both headers). */
enum mec_upload_result {
    MEC_UPLOAD_ACCEPTED = 1,
    MEC_UPLOAD_REJECTED = 2
};

typedef enum mec_upload_reply_kind {
    MEC_UPLOAD_REPLY_NONE = 0,
    MEC_UPLOAD_REPLY_ACK = 1,
    MEC_UPLOAD_REPLY_RESULT = 2
} mec_upload_reply_kind_t;

/* What to send back. ACK uses base_seq and received_mask; RESULT uses error, detail, result. */
typedef struct mec_upload_reply {
    mec_upload_reply_kind_t kind;
    uint16_t traj_id;
    uint16_t base_seq;
    uint32_t received_mask;
    uint16_t error;        /* magnitude of the status: 0 when accepted */
    uint16_t detail;       /* seq of the first refused record or MEC_UPLOAD_DETAIL_NONE */
    uint8_t result;        /* enum mec_upload_result */
} mec_upload_reply_t;

/*
 * Optional validation of a complete, CRC-verified trajectory: the same arguments as
 * mec_traj_load (start state, segments 1 .. N, N). Returns MEC_OK or a code; on failure
 * *bad_index is the index into segs of the first refused segment, or count for the start.
 */
typedef mec_status_t (*mec_upload_check_fn)(void *ctx, const mec_traj_point_t *start,
                                            const mec_traj_segment_t *segs, uint32_t count,
                                            uint32_t *bad_index);

typedef struct mec_upload_config {
    uint32_t timeout_ms;        /* session timeout, >= 1 */
    uint32_t ack_every;         /* ACK after this many new records, >= 1 */
    mec_upload_check_fn check;  /* may be NULL: then only CRC and start record are checked */
    void *check_ctx;
} mec_upload_config_t;

/* Monotonic counters (wrap at 2^32), for telemetry and tests. */
typedef struct mec_upload_stats {
    uint32_t begins;        /* sessions opened */
    uint32_t superseded;    /* open sessions replaced by a different BEGIN */
    uint32_t records;       /* new records stored */
    uint32_t duplicates;    /* records that had arrived before */
    uint32_t refused;       /* inputs refused with a code (wrong id, seq, no session, ...) */
    uint32_t accepted;      /* trajectories verified */
    uint32_t rejected;      /* sessions ended with a RESULT rejected */
    uint32_t timeouts;      /* sessions closed by timeout */
} mec_upload_stats_t;

typedef enum mec_upload_slot_state {
    MEC_UPLOAD_SLOT_FREE = 0,
    MEC_UPLOAD_SLOT_STAGING = 1,   /* receiving the open session */
    MEC_UPLOAD_SLOT_READY = 2,     /* verified, can be taken */
    MEC_UPLOAD_SLOT_ACTIVE = 3     /* taken: in use by the trajectory runner */
} mec_upload_slot_state_t;

/* The session. Fields are private: use the functions. */
typedef struct mec_upload {
    mec_upload_config_t cfg;
    mec_traj_segment_t *buf[MEC_UPLOAD_SLOTS];
    uint32_t capacity;                   /* records per buffer */
    uint32_t *recv_bits;
    uint32_t recv_words;
    mec_upload_slot_state_t slot_state[MEC_UPLOAD_SLOTS];
    uint16_t slot_id[MEC_UPLOAD_SLOTS];
    uint32_t slot_records[MEC_UPLOAD_SLOTS];
    uint32_t open;                       /* 1 while a session is open */
    uint32_t slot;                       /* staging slot of the open session */
    uint16_t traj_id;
    uint32_t record_count;               /* segment_count + 1 */
    uint32_t crc32;
    uint32_t received;                   /* distinct records in */
    uint32_t base;                       /* lowest missing record */
    uint32_t since_ack;
    uint32_t last_ms;
    mec_upload_reply_t last_result;      /* kind NONE until a session has ended */
    mec_upload_stats_t stats;
} mec_upload_t;

/*
 * Initialises *u with two record buffers of capacity_records each (so a trajectory may have up
 * to capacity_records - 1 segments) and a bitmap of recv_words words, at least
 * ceil(capacity_records / 32). The buffers stay owned by the caller and must outlive *u.
 * Returns MEC_OK, MEC_ERR_NULL, MEC_ERR_ARG (capacity < 2 or > MEC_UPLOAD_MAX_RECORDS, bitmap
 * too small, the two buffers the same, timeout_ms or ack_every 0).
 */
mec_status_t mec_upload_init(mec_upload_t *u, const mec_upload_config_t *cfg,
                             mec_traj_segment_t *buf0, mec_traj_segment_t *buf1,
                             uint32_t capacity_records, uint32_t *recv_bits, uint32_t recv_words);

/*
 * BEGIN. Opens a session (reply ACK with base_seq 0) or recognises a retransmission (reply
 * ACK with the progress). Refusals (reply RESULT rejected, nothing changes): MEC_ERR_ARG
 * (traj_id 0), MEC_ERR_TRAJ_EMPTY (segment_count 0), MEC_ERR_TRAJ_FULL (segment_count + 1 >
 * capacity), MEC_ERR_PROTO_BUSY (traj_id of the ACTIVE trajectory). MEC_ERR_NULL for NULL.
 */
mec_status_t mec_upload_on_begin(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                                 uint16_t segment_count, uint32_t crc32,
                                 mec_upload_reply_t *reply);

/*
 * One record. Stores it (reply ACK when one is due, see above). Refusals (reply NONE, nothing
 * changes): MEC_ERR_PROTO_SESSION (no open session or another traj_id), MEC_ERR_PROTO_SEQ
 * (seq > segment_count). MEC_ERR_NULL for NULL.
 */
mec_status_t mec_upload_on_record(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                                  uint16_t seq, const mec_traj_segment_t *record,
                                  mec_upload_reply_t *reply);

/*
 * END. With records missing: reply ACK, returns MEC_ERR_TRAJ_SEQUENCE, the session stays
 * open. Complete: verifies and closes the session; reply RESULT. Returns MEC_OK (accepted),
 * MEC_ERR_PROTO_CRC, MEC_ERR_TRAJ_DURATION (record 0 with a duration, detail 0), the check
 * hook's code (detail = seq of the refused record), or MEC_ERR_PROTO_SESSION (no session with
 * this id and no remembered RESULT for it). While no session is open, an END for the session
 * that ended last repeats its RESULT and returns its status. MEC_ERR_NULL for NULL.
 */
mec_status_t mec_upload_on_end(mec_upload_t *u, uint32_t now_ms, uint16_t traj_id,
                               mec_upload_reply_t *reply);

/*
 * ABORT. Closes the open session with this id: reply RESULT rejected MEC_ERR_PROTO_ABORTED,
 * returns MEC_OK. Otherwise returns MEC_ERR_PROTO_SESSION, reply RESULT rejected with it.
 */
mec_status_t mec_upload_on_abort(mec_upload_t *u, uint16_t traj_id, mec_upload_reply_t *reply);

/*
 * Timeouts: call periodically. Closes an open session that has been silent for timeout_ms
 * or longer: reply RESULT rejected MEC_ERR_PROTO_TIMEOUT. Returns MEC_OK (also when nothing
 * happened) or MEC_ERR_NULL.
 */
mec_status_t mec_upload_poll(mec_upload_t *u, uint32_t now_ms, mec_upload_reply_t *reply);

/*
 * Hands the verified trajectory traj_id to the runner: its buffer becomes ACTIVE and stays
 * unchanged until mec_upload_release. *start receives the start state, *segs the segments
 * 1 .. N and *count N, ready for mec_traj_load. Returns MEC_OK, MEC_ERR_NULL,
 * MEC_ERR_PROTO_NOT_READY (no READY trajectory with this id), MEC_ERR_STATE (another
 * trajectory is ACTIVE: release it first).
 */
mec_status_t mec_upload_take(mec_upload_t *u, uint16_t traj_id, const mec_traj_point_t **start,
                             const mec_traj_segment_t **segs, uint32_t *count);

/* Frees the ACTIVE buffer of traj_id. Returns MEC_OK, MEC_ERR_NULL or MEC_ERR_STATE. */
mec_status_t mec_upload_release(mec_upload_t *u, uint16_t traj_id);

/* State of buffer i (0 or 1) and the id it holds; FREE for a bad index. Cannot fail. */
mec_upload_slot_state_t mec_upload_slot_state(const mec_upload_t *u, uint32_t i, uint16_t *traj_id);

/* Trajectory id of the open session, 0 when none is open. Cannot fail (0 for NULL). */
uint16_t mec_upload_session_id(const mec_upload_t *u);

/* The counters (never NULL for a valid u). */
const mec_upload_stats_t *mec_upload_stats(const mec_upload_t *u);

/* ---- wire helpers ---------------------------------------------------------------------------
 * The record's wire form is the 40-byte little-endian layout of mec_traj.h. The CRC is CRC-32
 * of IEEE 802.3 (reflected polynomial 0xEDB88320, initial value and final xor 0xFFFFFFFF, as
 * zlib's crc32), over the wire forms of records 0 .. N in order. All cannot fail.
 */
void mec_upload_record_to_wire(const mec_traj_segment_t *record,
                               uint8_t out[MEC_UPLOAD_RECORD_BYTES]);
void mec_upload_record_from_wire(const uint8_t in[MEC_UPLOAD_RECORD_BYTES],
                                 mec_traj_segment_t *record);
/* CRC-32 over n bytes, continuing from crc (start with 0). */
uint32_t mec_upload_crc32(uint32_t crc, const uint8_t *data, uint32_t n);

#ifdef __cplusplus
}
#endif

#endif /* MECANUM_MEC_UPLOAD_H */
