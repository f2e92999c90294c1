/*
 * ctf_plant.h - truth dynamics of the two-satellite Coulomb formation (docs/model.md §1-§5).
 *
 * State layout (docs/model.md §1, Eq. 33), 0-based:
 *   X = [x, y, z, alpha, beta, eps, x', y', z', alpha', beta', eps'],   ' = d/dtau,
 *   x = X/l, eps = Ld/l (l in metres), tau = omega t.
 * All vectors are plain double arrays; no heap.
 */
#ifndef CTF_PLANT_H
#define CTF_PLANT_H

#include "ctf_sim.h"

/* Plant parameters, in SI units, with the derived constants. */
typedef struct {
    double nu, l, omega, omega_B;
    double m1, m2, m, b; /* m = m1 + m2, b = m1 m2 / m^2 */
    double kc, debye;    /* true Debye length [m] */
    int srp_enabled;
    double A1, A2; /* true areas [m^2] */
    double Cr, flux, c_light;
    double gamma, delta; /* cone, clock angle [rad] */
    double ws;           /* omega - omega_B [rad/s] */
    double x_l2;         /* CRTBP L2, non-dimensional, from the Moon */
    /* Truth-side input errors (docs/model.md §11). input_errors = 0: none, the fields below
     * are not read (a set built without them is the nominal plant, bit for bit). Else the
     * thrust that acts is thrust_rot (thrust_scale o T_cmd), the torques torque_scale o T,
     * the Coulomb force coulomb_scale x Eq. 25. Mass errors need no field: m1, m2 above are
     * the plant's own. */
    int input_errors;
    double thrust_scale[3];
    double thrust_rot[3][3]; /* a rotation matrix (orthonormal, det +1) */
    double torque_scale[2];
    double coulomb_scale;
} ctf_plant_params_t;

/* Physical commands held over a control period (zero-order hold). */
typedef struct {
    double thrust_N[3];  /* T_X, T_Y, T_Z, rotating frame [N] */
    double torque_Nm[2]; /* T_alpha, T_beta [N m] */
    double q_C[2];       /* charges q1, q2 [C] */
} ctf_plant_input_t;

/* What the plant computes besides dX/dtau at one evaluation (for truth messages). */
typedef struct {
    double srp1_N[3], srp2_N[3]; /* SRP force per satellite [N] */
    double d[6];                 /* d7..d12, non-dimensional */
    double U[6];                 /* U1..U6 from the commands, non-dimensional */
    double coulomb_N;            /* T_L from the charges at the current Ld [N] */
} ctf_plant_aux_t;

/*
 * Contracts (every function; see sim/ctf_plant.c for the equations and the paper's numbers):
 * - NULL pointer (other than aux) or invalid parameter set -> CTF_SIM_EARG; a non-finite
 *   input -> CTF_SIM_ENONFINITE; a state outside the model's domain (eps <= 0,
 *   |cos beta| < 1e-12, r1 or r2 < 1e-12) -> CTF_SIM_EDOMAIN; a non-finite result ->
 *   CTF_SIM_ENONFINITE. On any failure the outputs are left unchanged (rk4: X unchanged).
 * - params_check: the parameter set is usable (finite, positive where it must be, m = m1 + m2
 *   and b = m1 m2 / m^2 consistent); the plant knows no file format: the run module
 *   (sim/run/ctf_run.h) fills the struct from a scenario.
 * - state_check: X is finite and inside the model's domain.
 * - coulomb: T_L of Eq. 25 with the plant's (true) Debye length p->debye (times
 *   p->coulomb_scale when p->input_errors); > 0 repulsive.
 * - srp: forces on each satellite and d7..d12 at (tau, X); all zero when !p->srp_enabled.
 * - deriv: dX/dtau = f(X) + U + d (Eqs. 18-23, 33), U from the physical commands of in
 *   (through the input errors of docs/model.md §11 when p->input_errors; aux->U holds the
 *   inputs that act).
 * - rk4: one classical RK4 step of length h > 0 in tau, in held constant (zero-order hold).
 * - energy: Jacobi-type integral h = T2 - T0 + V + V_c (conserved when in = 0 except
 *   constant charges q1, q2, and SRP off).
 */
ctf_sim_status_t ctf_plant_params_check(const ctf_plant_params_t *p);
ctf_sim_status_t ctf_plant_state_check(const double X[CTF_SIM_NX]);
ctf_sim_status_t ctf_plant_coulomb(const ctf_plant_params_t *p, double Ld_m, double q1, double q2,
                                   double *TL_N); /* Eq. 25 */
ctf_sim_status_t ctf_plant_srp(const ctf_plant_params_t *p, double tau, const double X[CTF_SIM_NX],
                               double F1[3], double F2[3], double d[6]); /* Eq. 29-32, §5 */
ctf_sim_status_t ctf_plant_deriv(const ctf_plant_params_t *p, double tau,
                                 const double X[CTF_SIM_NX], const ctf_plant_input_t *in,
                                 double dX[CTF_SIM_NX], ctf_plant_aux_t *aux /* may be NULL */);
ctf_sim_status_t ctf_plant_rk4(const ctf_plant_params_t *p, double tau, double h,
                               const ctf_plant_input_t *in, double X[CTF_SIM_NX]); /* one step */
ctf_sim_status_t ctf_plant_energy(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                                  double q1, double q2, double *h); /* sum q' dL/dq' - L + V_c */

/* --- extensions (keep the declarations above unchanged) ---------------------------------- */

/* The energy of ctf_plant_energy split as h = h_orbit + h_tether, both per m omega^2 l^2:
 *   h_orbit  = 1/2 (x'^2+y'^2+z'^2) - 1/2 ((x+1-nu)^2 + y^2) - (1-nu)/r1 - nu/r2
 *              (the CRTBP Jacobi energy of C, -C_J/2),
 *   h_tether = 1/2 b (eps'^2 + eps^2 (beta'^2 + alpha'^2 cos^2 beta)) - 1/2 b eps^2 cos^2 beta
 *              - b eps^2 [(1-nu) P2(c1)/r1^3 + nu P2(c2)/r2^3] + V_c.
 * Neither part is conserved alone (the gravity gradient couples them); the sum is. h_orbit is
 * O(1) and h_tether is O(eps^2) (about 1e-13 for Ld = 30 m), so the split lets a caller see
 * the tether's energy budget, which rounding of the O(1) orbital term would hide in h. */
ctf_sim_status_t ctf_plant_energy_parts(const ctf_plant_params_t *p, const double X[CTF_SIM_NX],
                                        double q1, double q2, double *h_orbit, double *h_tether);

#endif /* CTF_PLANT_H */
