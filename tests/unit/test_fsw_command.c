/*
 * test_fsw_command.c - the command stage of the step (ctf_fsw_command, docs/control.md §6):
 * each limit flag is raised by a single channel over its limit, whichever channel it is
 * (the flag of a group is the OR over its channels), and each limited value is the limit
 * with the command's sign while the others keep T = m omega^2 l U (thrust), b m omega^2 U
 * (torques), written here from docs/control.md §6, not taken from the code.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "ctf_fsw.h"
#include "ctf_test_fsw.h"

static ctf_table_t g_t;

static int setup(void **state)
{
    (void)state;
    if (ctf_tf_paper_table(&g_t) != 0) {
        return -1;
    }
    g_t.feedforward = 0u; /* U is the feedback alone */
    return 0;
}

/* The command of U at the paper's X0, flags cleared first (the step clears them). */
static void command(const double U[CTF_NU], ctf_fsw_output_t *out)
{
    memset(out, 0, sizeof *out);
    assert_int_equal(ctf_fsw_command(&g_t, g_t.X0, U, out), CTF_OK);
}

static void test_one_thrust_axis_over_its_limit_raises_the_flag(void **state)
{
    const double mw2l = g_t.m * g_t.omega * g_t.omega * g_t.ctl.model.l;
    const double small = 0.25 * g_t.thrust_N / mw2l; /* a quarter of the limit */
    int axis, k;
    (void)state;
    for (axis = 0; axis < 3; ++axis) {
        double U[CTF_NU] = { small, -small, small, 0.0, 0.0, 0.0 };
        ctf_fsw_output_t out;
        command(U, &out);
        assert_int_equal(out.flags & CTF_FLAG_LIMIT_THRUST, 0);
        U[axis] = (axis == 1 ? -4.0 : 4.0) * g_t.thrust_N / mw2l; /* 4x the limit */
        command(U, &out);
        assert_int_equal(out.flags & CTF_FLAG_LIMIT_THRUST, CTF_FLAG_LIMIT_THRUST);
        assert_int_equal(out.flags & CTF_FLAG_LIMIT_TORQUE, 0);
        for (k = 0; k < 3; ++k) {
            const double want =
                k == axis ? (axis == 1 ? -g_t.thrust_N : g_t.thrust_N) : mw2l * U[k];
            assert_true(fabs(out.thrust_N[k] - want) <= 1e-15 * g_t.thrust_N);
        }
    }
}

static void test_one_torque_axis_over_its_limit_raises_the_flag(void **state)
{
    const double bmw2 = g_t.ctl.model.b * g_t.m * g_t.omega * g_t.omega;
    int axis;
    (void)state;
    for (axis = 0; axis < 2; ++axis) {
        double U[CTF_NU] = { 0.0, 0.0, 0.0, 0.5 * g_t.torque_Nm / bmw2, -0.5 * g_t.torque_Nm / bmw2,
                             0.0 };
        ctf_fsw_output_t out;
        command(U, &out);
        assert_int_equal(out.flags & CTF_FLAG_LIMIT_TORQUE, 0);
        assert_true(fabs(out.torque_Nm[0] - 0.5 * g_t.torque_Nm) <= 1e-15 * g_t.torque_Nm);
        U[3 + axis] = -3.0 * g_t.torque_Nm / bmw2;
        command(U, &out);
        assert_int_equal(out.flags & CTF_FLAG_LIMIT_TORQUE, CTF_FLAG_LIMIT_TORQUE);
        assert_true(fabs(out.torque_Nm[axis] + g_t.torque_Nm) <= 0.0);
        assert_true(fabs(out.torque_Nm[1 - axis] - (axis == 0 ? -0.5 : 0.5) * g_t.torque_Nm) <=
                    1e-15 * g_t.torque_Nm);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_one_thrust_axis_over_its_limit_raises_the_flag),
        cmocka_unit_test(test_one_torque_axis_over_its_limit_raises_the_flag),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
