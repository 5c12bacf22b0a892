/*
 * mec_mavlink_status.c - the MAVLink channel states of the program (see mec_dispatch.h).
 */
#include "mec_dispatch.h"

mavlink_status_t m_mavlink_status[MAVLINK_COMM_NUM_BUFFERS];
