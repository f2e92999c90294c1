/*
 * ctf_scenario.h - scenario files (JSON): the one parser and validator of the format.
 *
 * A scenario holds the physical parameters of the plant (docs/model.md §6), the initial
 * and target states (§7), the controller design (docs/control.md §2) and the run
 * settings. Units are SI unless a key names them (_km, _deg, _days); initial rates are
 * non-dimensional (d/dtau). docs/model.md lists every key.
 *
 * Host-side only (it uses stdio and cJSON): the plant program and the ground tool read
 * scenarios; the flight software never does - it reads the table the ground tool makes.
 *
 * Every failure is one line in err: "scenario FILE: key PATH: value V: expected E".
 */
#ifndef CTF_SCENARIO_H
#define CTF_SCENARIO_H

#include <stddef.h>
#include <stdint.h>

#define CTF_SCN_NX 12      /* state size (docs/model.md §1, Eq. 33) */
#define CTF_SCN_NU 6       /* real controls */
#define CTF_SCN_ERRLEN 512 /* room for one error line */
#define CTF_SCN_PATHLEN 256

/* Sensor groups of the `sensors` section (docs/navigation.md §2), in the filter's order;
 * the same ids as fsw/core/ctf_meas.h (config includes nothing of the project). */
#define CTF_SCN_SENSOR_OD 0
#define CTF_SCN_SENSOR_RANGE 1
#define CTF_SCN_SENSOR_ANGLES 2
#define CTF_SCN_SENSOR_GROUPS 3
#define CTF_SCN_SENSOR_M_MAX 6 /* components of the largest group (OD) */
#define CTF_SCN_NAV_NXI 18     /* filter state: X (12) and the empirical accelerations (6) */
#define CTF_SCN_NAV_NA 6       /* empirical accelerations, one per axis */
#define CTF_SCN_NAV_NZ 9       /* measured components: OD 6, range 1, angles 2 */
#define CTF_SCN_SEED_MAX 9007199254740992.0 /* 2^53: every seed below is exact in a double */

typedef enum {
    CTF_SCN_OK = 0,
    CTF_SCN_EIO = 1,     /* file cannot be read */
    CTF_SCN_ESYNTAX = 2, /* not JSON */
    CTF_SCN_EKEY = 3,    /* missing or unknown key */
    CTF_SCN_ETYPE = 4,   /* wrong JSON type or array length */
    CTF_SCN_ERANGE = 5,  /* non-finite or out-of-range value */
    CTF_SCN_EARG = 6,    /* NULL argument */
    CTF_SCN_ENOCONV = 7  /* an iteration did not converge (ctf_l2.h) */
} ctf_scn_status_t;

/* Controller structure (docs/control.md §4 and §7); the paper's is THETA_D. */
typedef enum {
    CTF_DESIGN_THETA_D = 0, /* T0 + T1 + T2 (paper) */
    CTF_DESIGN_LQR = 1,     /* T0 only: the theta-D law's own LQR part */
    CTF_DESIGN_SDRE = 2     /* Riccati at every step (baseline, host only) */
} ctf_design_t;

/* Which SDC factorization the controller uses (docs/control.md §3 and §8). */
typedef enum {
    CTF_SDC_MOON = 0,  /* Appendix A: f(X) = F(X) X, taken from the Moon (paper) */
    CTF_SDC_TARGET = 1 /* error dynamics about the target: f(X) - f(Xr) = Fe(X)(X - Xr) */
} ctf_sdc_t;

typedef struct {
    char path[CTF_SCN_PATHLEN]; /* the file it came from, for messages */

    /* plant constants (Table 1) */
    double nu;         /* M2/(M1+M2) */
    double l_m;        /* Earth-Moon distance l [m] */
    double omega;      /* rate of the primaries [rad/s] */
    double omega_B;    /* rate of the Earth-Moon system about the Sun [rad/s] */
    double m1, m2;     /* satellite masses [kg] */
    double kc;         /* Coulomb constant [N m^2/C^2] */
    double Cr;         /* reflectivity coefficient */
    double solar_flux; /* F [W/m^2] at 1 AU */
    double c_light;    /* c [m/s] */

    struct {
        int enabled;
        double A1, A2;    /* true sun-facing areas [m^2] */
        double cone_deg;  /* gamma */
        double clock_deg; /* delta */
    } srp;

    double debye_m; /* true Debye length, known to the plant [m] */

    struct {
        double dpos_km[3];        /* C's offset from L2 [km] */
        double alpha, beta;       /* libration angles [rad] */
        double Ld_m;              /* separation [m] */
        double rates[CTF_SCN_NU]; /* x' y' z' alpha' beta' eps' (non-dimensional); the
                                     * loader adds vel_mps / (l omega) to x' y' z' */
        double vel_mps[3];        /* optional: x' y' z' in m/s instead (default 0) */
    } initial;

    struct {
        double Ld_m; /* target separation [m]; C at the CRTBP L2, alpha = beta = 0 */
    } target;

    struct {
        double Q[CTF_SCN_NX];   /* diag of the state weight (non-dimensional state) */
        double R_u[CTF_SCN_NU]; /* diag of the weight on U */
        double rho;             /* weight on v is rho^2 I12 */
        double k[2], c[2];      /* zeta_i = 1 - k_i exp(-c_i tau) */
        double period_s;        /* control period [s] (zero-order hold) */
        double debye_m;         /* Debye length the flight software assumes [m] */
        int feedforward;        /* U_ff = -B^+(Xr) f(Xr) (docs/control.md §7) */
        ctf_design_t design;    /* optional, default "theta_d" */
        ctf_sdc_t sdc;          /* optional, default "moon" */
    } control;

    struct {
        double thrust_N;  /* per axis */
        double torque_Nm; /* per libration torque */
        double charge_C;  /* per charge magnitude */
    } limits;

    struct {
        double rk4_step_s;    /* fixed RK4 sub-step; divides control.period_s */
        double duration_days; /* length of the run */
    } sim;

    /* Optional: truth-side model errors the flight software does not know (docs/model.md
     * §11). Every key is optional; the defaults (scales 1, rotation 0) are the nominal plant.
     * The ground tool ignores the section: its table keeps m1, m2 and the nominal inputs.
     * present = 0 (no section, or a struct built by hand and zeroed): the nominal plant
     * whatever the other fields hold. */
    struct {
        int present;              /* the file has the section */
        double mass_scale[2];     /* plant masses m_i x mass_scale[i] */
        double thrust_scale[3];   /* per axis of the commanded thrust, before the rotation */
        double thrust_rot_rad[3]; /* rotation vector of the thrust misalignment [rad] */
        double torque_scale[2];   /* T_alpha, T_beta */
        double coulomb_scale;     /* on the Coulomb force the charges produce */
    } plant_errors;

    /* Optional: the sensors the plant flies (docs/navigation.md §2). has_sensors = 0 (no
     * section): the state message carries the perfect state and the fields below hold the
     * defaults. Physical units: OD sigma and bias in m (x y z) and m/s (x' y' z'), range in
     * m, angles in rad. Groups: sensors.group[CTF_SCN_SENSOR_*]; sigma and bias use their
     * first m entries (6, 1, 2), the rest are zero. Every key is optional; the defaults are
     * ctf_nav_defaults.h's (range and angles every control period). */
    int has_sensors;
    struct {
        int64_t seed; /* integer in [0, 2^53) */
        struct {
            int enabled;
            double sigma[CTF_SCN_SENSOR_M_MAX]; /* > 0 */
            double bias[CTF_SCN_SENSOR_M_MAX];
            double interval_s; /* a whole multiple of control.period_s */
            double latency_s;  /* a whole multiple of control.period_s, < interval_s */
            double dropout;    /* probability a measurement is lost, in [0, 1) */
        } group[CTF_SCN_SENSOR_GROUPS];
    } sensors;

    /* Optional: the navigation filter's tuning (docs/navigation.md §3.5), physical units;
     * absent keys (or the whole section) take ctf_nav_defaults.h's values. The ground tool
     * writes it into the table when has_sensors is set. */
    struct {
        double p0_sigma[CTF_SCN_NAV_NXI];   /* > 0: m x3, rad x2, m; m/s x3, rad/s x2, m/s;
                                           * then the 6 accelerations as sigma_a */
        double tau_a_s;                     /* > 0 */
        double sigma_a[CTF_SCN_NAV_NA];     /* >= 0: m/s^2 x3, rad/s^2 x2, m/s^2 */
        double q[CTF_SCN_NAV_NA];           /* >= 0: m^2/s^3 x3, rad^2/s^3 x2, m^2/s^3 */
        double bias_sigma[CTF_SCN_NAV_NZ];  /* >= 0: OD 6 (m, m/s), range (m), angles (rad) */
        double gate[CTF_SCN_SENSOR_GROUPS]; /* > 0: NIS gate per group */
        int64_t reject_hold;                /* 1 <= reject_hold < reject_safe <= 1e6 */
        int64_t reject_safe;
    } nav;
} ctf_scenario_t;

/* Reads and validates FILE. On failure returns the status and writes one line into err
 * (at most errlen bytes, NUL-terminated) naming the file, the key path, the value and what
 * was expected. */
ctf_scn_status_t ctf_scenario_load(const char *path, ctf_scenario_t *out, char *err, size_t errlen);

/* ctf_scenario_load with overrides: each sets[i] is "key.path=value" (a dotted key path,
 * array entries as key[i], e.g. "control.Q[5]=1e8", "sim.duration_days=2",
 * "control.design=lqr"); the value is JSON if it parses as JSON, else a string. The
 * overrides replace (or add) keys of the file's JSON before the one validation, so an
 * overridden value is checked and reported exactly like a value of the file (the message
 * names the file, the key, the value and what was expected). A malformed override, or a
 * path through a missing key or index, is CTF_SCN_EKEY (CTF_SCN_EARG without '='). */
ctf_scn_status_t ctf_scenario_load_overrides(const char *path, const char *const *sets, int nsets,
                                             ctf_scenario_t *out, char *err, size_t errlen);

/* The same from a JSON text in memory; name is used in messages in place of a path. */
ctf_scn_status_t ctf_scenario_parse(const char *json, const char *name, ctf_scenario_t *out,
                                    char *err, size_t errlen);

/* Number of RK4 sub-steps per control period (period_s / rk4_step_s, validated integer)
 * and number of control steps in the run (rounded to the nearest whole period). */
long ctf_scenario_substeps(const ctf_scenario_t *s);
long ctf_scenario_steps(const ctf_scenario_t *s);

/* Sensor group g (CTF_SCN_SENSOR_*) in control steps: it measures every N_g steps and
 * delivers L_g steps after the epoch (docs/navigation.md §2; validated whole numbers,
 * 0 <= L_g < N_g). 0 for a bad g. */
long ctf_scenario_sensor_interval_steps(const ctf_scenario_t *s, int g);
long ctf_scenario_sensor_latency_steps(const ctf_scenario_t *s, int g);

#endif /* CTF_SCENARIO_H */
