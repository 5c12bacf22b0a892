/*
 * mec.h - the whole public API of the Mecanum firmware core in one include.
 */
#ifndef MECANUM_MEC_H
#define MECANUM_MEC_H

#include "mecanum/mec_status.h"
#include "mecanum/mec_fix.h"
#include "mecanum/mec_geometry.h"
#include "mecanum/mec_kinematics.h"
#include "mecanum/mec_alloc.h"
#include "mecanum/mec_traj.h"
#include "mecanum/mec_odometry.h"
#include "mecanum/mec_control.h"
#include "mecanum/mec_params.h"
#include "mecanum/mec_upload.h"

#endif /* MECANUM_MEC_H */
