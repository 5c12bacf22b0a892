<?xml version="1.0"?>
<!--
  Mecanum robot controller: MAVLink 2 dialect.
  Message ids 44000 - 44099 (no other public dialect uses them).
  Every application message has a twin of the same name, fields and units in mecanum.dbc;
  its payload fits one classic CAN frame, except MEC_TRAJ_SEGMENT, which CAN carries in the
  frames MEC_TRAJ_SEG_HEAD and MEC_TRAJ_SEG_P1 .. P5. docs/protocol.md describes the sessions.
  Error codes travel as their magnitude (enum MEC_ERROR): field value v means core status -v.
-->
<mavlink>
  <include>common.xml</include>
  <version>1</version>
  <dialect>44</dialect>
  <enums>
    <enum name="MEC_MODE">
      <description>Operating mode of the robot (HEARTBEAT.custom_mode and MEC_STATUS.mode).</description>
      <entry value="0" name="MEC_MODE_DISARMED"><description>Motors are off and commands that move the robot are refused until it is armed.</description></entry>
      <entry value="1" name="MEC_MODE_IDLE"><description>Armed and holding still, ready for a trajectory start or teleoperation.</description></entry>
      <entry value="2" name="MEC_MODE_RUNNING"><description>Following a verified trajectory.</description></entry>
      <entry value="3" name="MEC_MODE_PAUSED"><description>A trajectory is paused at its current reference and can be resumed.</description></entry>
      <entry value="4" name="MEC_MODE_STOPPING"><description>Decelerating under control to a standstill after a stop command or a watchdog timeout.</description></entry>
      <entry value="5" name="MEC_MODE_TELEOP"><description>Following body-velocity commands from the operator.</description></entry>
      <entry value="6" name="MEC_MODE_ESTOP"><description>Emergency stop: motors are off and the stop is latched until it is cleared.</description></entry>
      <entry value="7" name="MEC_MODE_FAULT"><description>A fault stopped the robot; MEC_STATUS.fault_flags says which, and the fault latches until it is cleared.</description></entry>
    </enum>
    <enum name="MEC_BOARD">
      <description>Board a firmware build runs on (MEC_IDENTITY.board_id; the same ids as the image header's board_id).</description>
      <entry value="0" name="MEC_BOARD_SITL"><description>The firmware built as a host process (SITL) with its simulated plant.</description></entry>
      <entry value="1" name="MEC_BOARD_STM32F405_ROBOT"><description>The robot's STM32F405 controller.</description></entry>
      <entry value="2" name="MEC_BOARD_QEMU_NETDUINOPLUS2"><description>The STM32F405 image for QEMU's netduinoplus2 machine, with a host-side plant.</description></entry>
    </enum>
    <enum name="MEC_CMD">
      <description>Commands carried by MEC_COMMAND.</description>
      <entry value="1" name="MEC_CMD_ARM"><description>Arm the motors; the robot enters MEC_MODE_IDLE.</description></entry>
      <entry value="2" name="MEC_CMD_DISARM"><description>Disarm the motors; refused while the robot moves.</description></entry>
      <entry value="3" name="MEC_CMD_START"><description>Start the verified trajectory whose id is given in traj_id.</description></entry>
      <entry value="4" name="MEC_CMD_PAUSE"><description>Pause the running trajectory.</description></entry>
      <entry value="5" name="MEC_CMD_RESUME"><description>Resume the paused trajectory.</description></entry>
      <entry value="6" name="MEC_CMD_STOP"><description>Stop with a controlled deceleration and hold.</description></entry>
      <entry value="7" name="MEC_CMD_ESTOP"><description>Emergency stop: motors off at once, latched until MEC_CMD_CLEAR.</description></entry>
      <entry value="8" name="MEC_CMD_CLEAR"><description>Clear a latched emergency stop, watchdog stop or fault.</description></entry>
      <entry value="9" name="MEC_CMD_IDENTIFY"><description>Ask the robot to send MEC_IDENTITY and MEC_BUILD_ID.</description></entry>
    </enum>
    <enum name="MEC_FAULT" bitmask="true">
      <description>Fault and limit flags (MEC_STATUS.fault_flags, MEC_EVENT.flag).</description>
      <entry value="1" name="MEC_FAULT_WATCHDOG"><description>Velocity commands stopped arriving within the watchdog time, so the robot stopped.</description></entry>
      <entry value="2" name="MEC_FAULT_ESTOP"><description>An emergency stop was commanded and is latched.</description></entry>
      <entry value="4" name="MEC_FAULT_SUPPLY"><description>The supply voltage is outside its allowed range.</description></entry>
      <entry value="8" name="MEC_FAULT_ENCODER"><description>An encoder reported an impossible count change.</description></entry>
      <entry value="16" name="MEC_FAULT_SLIP"><description>The slip residual exceeded its limit: a wheel is slipping.</description></entry>
      <entry value="32" name="MEC_FAULT_SATURATION"><description>A motor voltage reached the supply limit and the motion was scaled down.</description></entry>
      <entry value="64" name="MEC_FAULT_TRACKING"><description>The tracking error exceeded its limit.</description></entry>
    </enum>
    <enum name="MEC_EVENT_KIND">
      <description>What a MEC_EVENT reports.</description>
      <entry value="1" name="MEC_EVENT_KIND_FAULT_SET"><description>A fault flag was raised.</description></entry>
      <entry value="2" name="MEC_EVENT_KIND_FAULT_CLEARED"><description>A fault flag was cleared.</description></entry>
      <entry value="3" name="MEC_EVENT_KIND_LIMIT"><description>A limit was reached and the command was bent to respect it.</description></entry>
      <entry value="4" name="MEC_EVENT_KIND_REFUSED"><description>An input was refused; the error field says why and nothing changed.</description></entry>
    </enum>
    <enum name="MEC_UPLOAD_RESULT">
      <description>Outcome of a trajectory upload (MEC_TRAJ_RESULT.result).</description>
      <entry value="1" name="MEC_UPLOAD_RESULT_ACCEPTED"><description>The trajectory is complete, its CRC matches and every segment passed its checks: it can be started.</description></entry>
      <entry value="2" name="MEC_UPLOAD_RESULT_REJECTED"><description>The upload failed; the error field gives the reason and detail the first bad record, and nothing of it can run.</description></entry>
    </enum>
    <enum name="MEC_ERROR">
      <description>Stable error codes. A field of this enum holds the magnitude v of the firmware status -v; 0 is success. Codes are never renumbered or reused.</description>
      <entry value="0" name="MEC_ERROR_OK"><description>Success.</description></entry>
      <entry value="1" name="MEC_ERROR_NULL"><description>Internal error: a required reference was missing.</description></entry>
      <entry value="2" name="MEC_ERROR_ARG"><description>A value is outside its documented range.</description></entry>
      <entry value="3" name="MEC_ERROR_STATE"><description>The request is not allowed in the current state.</description></entry>
      <entry value="4" name="MEC_ERROR_UNSUPPORTED"><description>This firmware build does not implement the requested mode or option.</description></entry>
      <entry value="100" name="MEC_ERROR_OVERFLOW"><description>A result would not fit its fixed-point format.</description></entry>
      <entry value="200" name="MEC_ERROR_GEOM_WHEEL_RADIUS"><description>The wheel radius is zero, negative or out of range.</description></entry>
      <entry value="201" name="MEC_ERROR_GEOM_ROLLER_ANGLE"><description>A roller angle is out of range or parallel to the wheel's direction of motion.</description></entry>
      <entry value="202" name="MEC_ERROR_GEOM_RANK"><description>The wheels and rollers cannot control all three body velocities.</description></entry>
      <entry value="203" name="MEC_ERROR_GEOM_POSITION"><description>A wheel position is out of range.</description></entry>
      <entry value="204" name="MEC_ERROR_GEOM_MASS"><description>A mass is zero, negative or out of range.</description></entry>
      <entry value="205" name="MEC_ERROR_GEOM_INERTIA"><description>An inertia is negative or out of range.</description></entry>
      <entry value="206" name="MEC_ERROR_GEOM_MOTOR"><description>The motor constants or the gear ratio are invalid.</description></entry>
      <entry value="207" name="MEC_ERROR_GEOM_SUPPLY"><description>The supply voltage limit is zero, negative or out of range.</description></entry>
      <entry value="208" name="MEC_ERROR_GEOM_ENCODER"><description>The encoder resolution is zero or out of range.</description></entry>
      <entry value="209" name="MEC_ERROR_GEOM_PERIOD"><description>The control period is out of range.</description></entry>
      <entry value="210" name="MEC_ERROR_GEOM_CONDITION"><description>The robot geometry is too ill-conditioned for the fixed-point formats.</description></entry>
      <entry value="300" name="MEC_ERROR_PARAM_INDEX"><description>No parameter has this index.</description></entry>
      <entry value="301" name="MEC_ERROR_PARAM_NAME"><description>No parameter has this name.</description></entry>
      <entry value="302" name="MEC_ERROR_PARAM_TYPE"><description>The parameter value was given with the wrong type.</description></entry>
      <entry value="303" name="MEC_ERROR_PARAM_RANGE"><description>The parameter value is outside its allowed range.</description></entry>
      <entry value="304" name="MEC_ERROR_PARAM_READ_ONLY"><description>This parameter cannot be set.</description></entry>
      <entry value="400" name="MEC_ERROR_TRAJ_DURATION"><description>A segment duration is outside its limits (the start record must have duration 0).</description></entry>
      <entry value="401" name="MEC_ERROR_TRAJ_VALUE"><description>A segment value is outside its limit or the segment moves too far for its duration.</description></entry>
      <entry value="402" name="MEC_ERROR_TRAJ_FULL"><description>The trajectory has more segments than the robot can store.</description></entry>
      <entry value="403" name="MEC_ERROR_TRAJ_EMPTY"><description>The trajectory has no segment.</description></entry>
      <entry value="404" name="MEC_ERROR_TRAJ_SEQUENCE"><description>A segment is out of order or the trajectory is not complete.</description></entry>
      <entry value="405" name="MEC_ERROR_TRAJ_START"><description>The trajectory starts farther from the robot's pose than START_TOL_MM or START_TOL_MRAD allow; drive the robot to its start or make the trajectory start where the robot is.</description></entry>
      <entry value="500" name="MEC_ERROR_ODOM_DELTA"><description>An encoder count changed more than possible in one step.</description></entry>
      <entry value="501" name="MEC_ERROR_ODOM_STEP"><description>One odometry update would move the robot further than the per-step limit.</description></entry>
      <entry value="502" name="MEC_ERROR_ODOM_MODE"><description>The odometry mode or counter width is unknown.</description></entry>
      <entry value="600" name="MEC_ERROR_CTRL_INPUT"><description>A control input is outside its fixed-point range.</description></entry>
      <entry value="700" name="MEC_ERROR_PROTO_SESSION"><description>No upload session with this trajectory id is open.</description></entry>
      <entry value="701" name="MEC_ERROR_PROTO_SEQ"><description>A record sequence number is beyond the trajectory announced at begin.</description></entry>
      <entry value="702" name="MEC_ERROR_PROTO_CRC"><description>The CRC-32 of the received trajectory differs from the one announced at begin, so it was discarded.</description></entry>
      <entry value="703" name="MEC_ERROR_PROTO_TIMEOUT"><description>The upload session received nothing for longer than its timeout and was closed.</description></entry>
      <entry value="704" name="MEC_ERROR_PROTO_ABORTED"><description>The upload was aborted by the host.</description></entry>
      <entry value="705" name="MEC_ERROR_PROTO_SUPERSEDED"><description>A new upload began before this one ended and replaced it.</description></entry>
      <entry value="706" name="MEC_ERROR_PROTO_BUSY"><description>The trajectory id is in use by the running trajectory; choose another id.</description></entry>
      <entry value="707" name="MEC_ERROR_PROTO_NOT_READY"><description>No verified trajectory with this id is ready to run.</description></entry>
      <entry value="708" name="MEC_ERROR_PROTO_HASH"><description>The robot's protocol definitions differ from the host's: upgrade the side with the older protocol.</description></entry>
      <entry value="709" name="MEC_ERROR_PROTO_SIGNATURE"><description>A message that moves the robot or changes its state was unsigned, wrongly signed or replayed while a signing key is provisioned, so it was ignored.</description></entry>
    </enum>
  </enums>
  <messages>
    <!-- ==== commands (host to robot) ==== -->
    <message id="44000" name="MEC_COMMAND">
      <description>A command; the robot answers with MEC_COMMAND_ACK.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint8_t" name="command" enum="MEC_CMD">The command.</field>
      <field type="uint16_t" name="traj_id">Trajectory id for MEC_CMD_START, else 0.</field>
    </message>
    <message id="44001" name="MEC_TELEOP">
      <description>Body-velocity command for teleoperation; the command watchdog stops the robot when these stop arriving.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="int16_t" name="vx_mm_s" units="mm/s">Forward body velocity.</field>
      <field type="int16_t" name="vy_mm_s" units="mm/s">Leftward body velocity.</field>
      <field type="int16_t" name="omega_mrad_s" units="mrad/s">Yaw rate, counter-clockwise positive.</field>
    </message>
    <message id="44002" name="MEC_COMMAND_ACK">
      <description>Answer to MEC_COMMAND.</description>
      <field type="uint8_t" name="command" enum="MEC_CMD">The command answered.</field>
      <field type="uint16_t" name="error" enum="MEC_ERROR">0 if done, else why it was refused.</field>
      <field type="uint8_t" name="mode" enum="MEC_MODE">Mode after the command.</field>
    </message>
    <!-- ==== status and events (robot to host) ==== -->
    <message id="44003" name="MEC_STATUS">
      <description>Mode, latched faults and trajectories, sent with every heartbeat.</description>
      <field type="uint32_t" name="fault_flags" enum="MEC_FAULT" display="bitmask">Latched faults.</field>
      <field type="uint16_t" name="active_traj_id">Id of the trajectory running or paused, 0 if none.</field>
      <field type="uint8_t" name="mode" enum="MEC_MODE">Operating mode.</field>
    </message>
    <message id="44004" name="MEC_EVENT">
      <description>A fault or limit event, sent once when it happens.</description>
      <field type="int32_t" name="value">The value that triggered the event, in the unit of the limit concerned; for a refusal, the id of the refused message, or the index of the refused parameter.</field>
      <field type="uint16_t" name="error" enum="MEC_ERROR">Error code of a refusal, else 0.</field>
      <field type="uint8_t" name="kind" enum="MEC_EVENT_KIND">What happened.</field>
      <field type="uint8_t" name="flag" enum="MEC_FAULT">The fault or limit flag concerned, 0 for a refusal.</field>
    </message>
    <!-- ==== trajectory upload ==== -->
    <message id="44010" name="MEC_TRAJ_BEGIN">
      <description>Opens an upload session: the trajectory is the start record (seq 0) followed by segment_count segments (seq 1 .. segment_count).</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="traj_id">Trajectory id chosen by the host, 1 .. 65535.</field>
      <field type="uint16_t" name="segment_count">Number of segments after the start record.</field>
      <field type="uint32_t" name="crc32">CRC-32 (IEEE 802.3, as zlib) over the 40-byte records seq 0 .. segment_count in order.</field>
    </message>
    <message id="44011" name="MEC_TRAJ_SEGMENT">
      <description>One record of the trajectory in the core's segment representation (mec_traj.h): the first ten fields are its 40-byte little-endian layout. Record 0 carries the start state with duration 0.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the session.</field>
      <field type="uint16_t" name="seq">Record sequence number, 0 .. segment_count.</field>
      <field type="uint32_t" name="duration_us" units="us">Segment duration (0 for the start record).</field>
      <field type="int32_t" name="x_um" units="um">World x at the segment end.</field>
      <field type="int32_t" name="y_um" units="um">World y at the segment end.</field>
      <field type="int32_t" name="psi_urad" units="urad">Unwrapped heading at the segment end.</field>
      <field type="int32_t" name="vx_um_s" units="um/s">World x velocity at the segment end.</field>
      <field type="int32_t" name="vy_um_s" units="um/s">World y velocity at the segment end.</field>
      <field type="int32_t" name="omega_urad_s" units="urad/s">Yaw rate at the segment end.</field>
      <field type="int32_t" name="ax_um_s2" units="um/s/s">World x acceleration at the segment end.</field>
      <field type="int32_t" name="ay_um_s2" units="um/s/s">World y acceleration at the segment end.</field>
      <field type="int32_t" name="alpha_urad_s2" units="urad/s/s">Yaw acceleration at the segment end.</field>
    </message>
    <message id="44012" name="MEC_TRAJ_END">
      <description>The host has sent every record; the robot answers MEC_TRAJ_RESULT, or MEC_TRAJ_ACK when records are missing.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the session.</field>
    </message>
    <message id="44013" name="MEC_TRAJ_ABORT">
      <description>The host abandons the upload session; the robot answers MEC_TRAJ_RESULT rejected with MEC_ERROR_PROTO_ABORTED.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the session.</field>
    </message>
    <message id="44014" name="MEC_TRAJ_ACK">
      <description>Selective acknowledgement: every record below base_seq was received, bit i of received_mask tells whether record base_seq + 1 + i was; the host resends the others.</description>
      <field type="uint32_t" name="received_mask">Bit i set: record base_seq + 1 + i received.</field>
      <field type="uint16_t" name="traj_id">Trajectory id of the session.</field>
      <field type="uint16_t" name="base_seq">Lowest missing record, segment_count + 1 when all arrived.</field>
    </message>
    <message id="44015" name="MEC_TRAJ_RESULT">
      <description>Outcome of the upload session.</description>
      <field type="uint16_t" name="traj_id">Trajectory id of the session.</field>
      <field type="uint16_t" name="error" enum="MEC_ERROR">0 when accepted, else the reason.</field>
      <field type="uint16_t" name="detail">Sequence number of the first refused record, 65535 if none.</field>
      <field type="uint8_t" name="result" enum="MEC_UPLOAD_RESULT">Accepted or rejected.</field>
    </message>
    <!-- ==== telemetry (robot to host) ==== -->
    <message id="44020" name="MEC_POSE">
      <description>Odometry position of the body centre in the world frame.</description>
      <field type="int32_t" name="x_mm" units="mm">World x.</field>
      <field type="int32_t" name="y_mm" units="mm">World y.</field>
    </message>
    <message id="44021" name="MEC_HEADING_VEL">
      <description>Heading and body velocity from odometry.</description>
      <field type="int16_t" name="psi_mrad" units="mrad">Heading wrapped to -pi .. pi.</field>
      <field type="int16_t" name="vx_mm_s" units="mm/s">Forward body velocity.</field>
      <field type="int16_t" name="vy_mm_s" units="mm/s">Leftward body velocity.</field>
      <field type="int16_t" name="omega_mrad_s" units="mrad/s">Yaw rate.</field>
    </message>
    <message id="44022" name="MEC_WHEEL_STATE">
      <description>Rate and voltage of one wheel.</description>
      <field type="int32_t" name="rate_mrad_s" units="mrad/s">Measured wheel rate after the gearbox.</field>
      <field type="int16_t" name="voltage_mv" units="mV">Commanded motor voltage.</field>
      <field type="uint8_t" name="wheel">Wheel number, 1 front-left, 2 front-right, 3 rear-left, 4 rear-right.</field>
    </message>
    <message id="44023" name="MEC_WHEEL_COUNT">
      <description>Encoder count of one wheel.</description>
      <field type="int32_t" name="count">Encoder count, wrapping.</field>
      <field type="uint8_t" name="wheel">Wheel number, 1 .. 4.</field>
    </message>
    <message id="44024" name="MEC_SLIP">
      <description>Slip residual: the part of the four measured wheel rates that no rigid motion explains.</description>
      <field type="int32_t" name="residual_mrad_s" units="mrad/s">Residual n . phi_dot.</field>
    </message>
    <message id="44025" name="MEC_TRAJ_PROGRESS">
      <description>Progress of the running trajectory.</description>
      <field type="uint32_t" name="time_ms" units="ms">Time since the trajectory started.</field>
      <field type="uint16_t" name="traj_id">Running trajectory, 0 if none.</field>
      <field type="uint16_t" name="segment_index">Active segment, 1 .. segment_count.</field>
    </message>
    <message id="44026" name="MEC_TRACKING_ERROR">
      <description>Reference minus measured pose, world frame.</description>
      <field type="int16_t" name="ex_mm" units="mm">x error.</field>
      <field type="int16_t" name="ey_mm" units="mm">y error.</field>
      <field type="int16_t" name="epsi_mrad" units="mrad">Heading error.</field>
    </message>
    <!-- ==== identity (robot to host) ==== -->
    <message id="44030" name="MEC_IDENTITY">
      <description>Firmware version and protocol hash; the host refuses a robot whose protocol hash differs from its own.</description>
      <field type="uint32_t" name="protocol_hash">First 32 bits of the SHA-256 of the canonical form of mecanum.xml and mecanum.dbc.</field>
      <field type="uint8_t" name="version_major">Firmware major version.</field>
      <field type="uint8_t" name="version_minor">Firmware minor version.</field>
      <field type="uint8_t" name="version_patch">Firmware patch version.</field>
      <field type="uint8_t" name="board_id" enum="MEC_BOARD">Board the firmware was built for; a host flashing an image compares it with the image header.</field>
    </message>
    <message id="44031" name="MEC_BUILD_ID">
      <description>Build hash of the firmware (first 64 bits of the source commit).</description>
      <field type="uint64_t" name="build_hash">Build hash.</field>
    </message>
    <!-- ==== parameters by index (exact int32 values, refusals with a reason) ==== -->
    <message id="44040" name="MEC_PARAM_GET">
      <description>Asks for the value of parameter index; the robot answers MEC_PARAM_VALUE.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="index">Parameter index in the firmware's parameter table, from 0.</field>
    </message>
    <message id="44041" name="MEC_PARAM_SET">
      <description>Sets parameter index; the robot validates the value against the table range and the whole robot geometry, and answers MEC_PARAM_VALUE.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint16_t" name="index">Parameter index in the firmware's parameter table, from 0.</field>
      <field type="int32_t" name="value">New value, in the unit the parameter's name carries.</field>
    </message>
    <message id="44042" name="MEC_PARAM_VALUE">
      <description>Answer to MEC_PARAM_GET and MEC_PARAM_SET: the value after the request (unchanged when refused).</description>
      <field type="int32_t" name="value">Value of the parameter, 0 when the index does not exist.</field>
      <field type="uint16_t" name="index">Parameter index.</field>
      <field type="uint16_t" name="error" enum="MEC_ERROR">0, or why the request was refused.</field>
    </message>
    <!-- ==== plant link (QEMU board only: a host-side plant serves the motors and encoders; serial
         only, no twin in mecanum.dbc: the QEMU machine has no CAN; docs/board-stm32f4.md) ==== -->
    <message id="44050" name="MEC_PLANT_COUNTS">
      <description>Lockstep plant link of the QEMU image: the host-side plant's encoder counters before control tick `tick`. The image runs exactly one control tick on them and answers MEC_PLANT_DRIVE; from the first one on it runs ticks on these only (the plant is its clock). A robot with encoders ignores it.</description>
      <field type="uint8_t" name="target_system">System id of the robot.</field>
      <field type="uint8_t" name="target_component">Component id of the robot.</field>
      <field type="uint32_t" name="tick">Plant steps done so far (the tick these counts belong to), from 0.</field>
      <field type="uint32_t" name="count_1">Counter of wheel 1, wrapping at the robot's encoder width (ENC_BITS).</field>
      <field type="uint32_t" name="count_2">Counter of wheel 2.</field>
      <field type="uint32_t" name="count_3">Counter of wheel 3.</field>
      <field type="uint32_t" name="count_4">Counter of wheel 4.</field>
    </message>
    <message id="44051" name="MEC_PLANT_DRIVE">
      <description>Answer to MEC_PLANT_COUNTS after the control tick ran: the motor drive the plant holds for the next step, U_i = supply * duty_i / 65536 while armed, 0 otherwise.</description>
      <field type="uint32_t" name="tick">The tick of the MEC_PLANT_COUNTS answered.</field>
      <field type="int32_t" name="duty_1">PWM duty of wheel 1 in Q16 (65536 = full supply forward), as the HAL applies it (clamped to +-65536).</field>
      <field type="int32_t" name="duty_2">PWM duty of wheel 2 in Q16.</field>
      <field type="int32_t" name="duty_3">PWM duty of wheel 3 in Q16.</field>
      <field type="int32_t" name="duty_4">PWM duty of wheel 4 in Q16.</field>
      <field type="uint8_t" name="armed">1 while the motor outputs are armed, else 0 (the duties are then 0).</field>
      <field type="uint8_t" name="mode" enum="MEC_MODE">Mode after the tick.</field>
    </message>
  </messages>
</mavlink>
