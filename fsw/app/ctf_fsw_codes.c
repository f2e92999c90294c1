/*
 * ctf_fsw_codes.c - the flight software's codes (fsw/core/ctf_status.h) are the ones of
 * the messages (lcm_types/command_t.lcm, health_t.lcm): checked at compile time, so that a
 * change on one side without the other does not build. The harness reads the codes from
 * the generated LCM types and from `ctf-fsw constants`, never from a copy.
 */
#include <stdint.h>

#include "ctf_app.h"
#include "ctf_command_t.h"
#include "ctf_dims.h" /* CTF_STATIC_ASSERT */
#include "ctf_health_t.h"
#include "ctf_state_t.h"

CTF_STATIC_ASSERT(CTF_MODE_NOMINAL == CTF_COMMAND_T_MODE_NOMINAL, mode_nominal);
CTF_STATIC_ASSERT(CTF_MODE_HOLD == CTF_COMMAND_T_MODE_HOLD, mode_hold);
CTF_STATIC_ASSERT(CTF_MODE_SAFE == CTF_COMMAND_T_MODE_SAFE, mode_safe);
CTF_STATIC_ASSERT(CTF_FLAG_LIMIT_THRUST == CTF_COMMAND_T_FLAG_LIMIT_THRUST, flag_limit_thrust);
CTF_STATIC_ASSERT(CTF_FLAG_LIMIT_TORQUE == CTF_COMMAND_T_FLAG_LIMIT_TORQUE, flag_limit_torque);
CTF_STATIC_ASSERT(CTF_FLAG_LIMIT_CHARGE == CTF_COMMAND_T_FLAG_LIMIT_CHARGE, flag_limit_charge);
CTF_STATIC_ASSERT(CTF_FLAG_STALE_INPUT == CTF_COMMAND_T_FLAG_STALE_INPUT, flag_stale_input);
CTF_STATIC_ASSERT(CTF_FLAG_SAFE == CTF_COMMAND_T_FLAG_SAFE, flag_safe);
CTF_STATIC_ASSERT(CTF_FLAG_INPUT_ERROR == CTF_COMMAND_T_FLAG_INPUT_ERROR, flag_input_error);

/* the sizes of the message arrays are the core's */
CTF_STATIC_ASSERT(sizeof(((ctf_state_t *)0)->x) == CTF_NX * sizeof(double), state_x);
CTF_STATIC_ASSERT(sizeof(((ctf_command_t *)0)->u) == CTF_NU * sizeof(double), command_u);
CTF_STATIC_ASSERT(sizeof(((ctf_command_t *)0)->thrust_N) == 3 * sizeof(double), command_thrust);
CTF_STATIC_ASSERT(sizeof(((ctf_command_t *)0)->q_C) == 2 * sizeof(double), command_q);
/* every status fits the int32 reason and status fields; every mode the int8 mode field */
CTF_STATIC_ASSERT(CTF_STATUS_COUNT - 1 <= INT32_MAX, status_range);
CTF_STATIC_ASSERT(CTF_MODE_COUNT - 1 <= INT8_MAX, mode_range);
