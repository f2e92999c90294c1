"""The plant's sensor models in Python, written from docs/navigation.md §2 (not from the C code
in sim/ctf_sensors.c): the counter-based random numbers, the measurement of a group from the
true state, its epochs and its delivery step, and what the state messages of a run must carry.

The harness uses it to check the plant (tests/py/test_sensors.py: C and Python agree on the
same truth, the measurement statistics match the configuration) and the navigation checks use
it to know what the flight software was given.

Units: states are the model's (docs/model.md §1); the scenario's sigma and bias are physical
(m, m/s, rad) and are divided by each component's unit c_j (l for lengths, l omega for rates,
1 for angles).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import lcmtypes
from .scenario import SENSOR_GROUPS, Scenario, sensor_steps

__all__ = ["GROUP_IDS", "X_INDEX", "DROPOUT_J", "mix", "key", "uniform", "normal", "units",
           "Measurements", "measure", "epochs", "expected_messages", "valid_bits"]

# docs/navigation.md §1: the group ids the generator is keyed with (1 OD, 2 range, 3 angles)
GROUP_IDS: dict[str, int] = {"od": 1, "range": 2, "angles": 3}
# the components of X each group measures (docs/navigation.md §1; X as docs/model.md §1)
X_INDEX: dict[str, tuple[int, ...]] = {"od": (0, 1, 2, 6, 7, 8), "range": (5,), "angles": (3, 4)}


@functools.cache
def valid_bits() -> dict[str, int]:
    """The state message's valid bit of each group (state_t.VALID_*, the generated type)."""
    st = lcmtypes.load().state_t
    return {"od": int(st.VALID_OD), "range": int(st.VALID_RANGE),
            "angles": int(st.VALID_ANGLES)}

DROPOUT_J = 1000  # the component number of the dropout draw

_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_C1 = np.uint64(0xBF58476D1CE4E5B9)
_C2 = np.uint64(0x94D049BB133111EB)


def mix(z: np.ndarray | int) -> np.ndarray:
    """SplitMix64's finaliser (with its increment), unsigned 64-bit, element-wise."""
    z = np.asarray(z, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = z + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _C1
        z = (z ^ (z >> np.uint64(27))) * _C2
    return z ^ (z >> np.uint64(31))


def key(seed: int, g: int, k: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
    """mix(mix(mix(mix(seed) ^ g) ^ k) ^ j), broadcast over k and j."""
    u = np.uint64
    s = mix(u(seed)) ^ u(g)
    return mix(mix(mix(s) ^ np.asarray(k, dtype=np.uint64)) ^ np.asarray(j, dtype=np.uint64))


def uniform(seed: int, g: int, k: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
    """((key >> 11) + 0.5) 2^-53, in (0, 1)."""
    top = (key(seed, g, k, j) >> np.uint64(11)).astype(np.float64)
    return (top + 0.5) * 2.0 ** -53


def normal(seed: int, g: int, k: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
    """Box-Muller from the uniforms of components 2 j and 2 j + 1."""
    j = np.asarray(j, dtype=np.uint64)
    u1 = uniform(seed, g, k, np.uint64(2) * j)
    u2 = uniform(seed, g, k, np.uint64(2) * j + np.uint64(1))
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def units(s: Scenario, group: str) -> np.ndarray:
    """c_j of each component of the group: l for x y z and eps, l omega for x' y' z', 1 for
    the angles."""
    l, lw = s.l_m, s.l_m * s.omega
    return np.array({"od": (l, l, l, lw, lw, lw), "range": (l,), "angles": (1.0, 1.0)}[group])


@dataclass(frozen=True)
class Measurements:
    """The measurements of one group at the steps k (n,): z (n, m), valid (n,) (False: lost
    by dropout), tau (n,) the epochs, deliver (n,) the steps whose state messages carry them."""

    group: str
    k: np.ndarray
    tau: np.ndarray
    z: np.ndarray
    valid: np.ndarray
    deliver: np.ndarray


def epoch_tau(s: Scenario, k: np.ndarray) -> np.ndarray:
    """The time of step k as the state message gives it: tau = (k period_s) omega."""
    return (np.asarray(k, dtype=np.float64) * s.control.period_s) * s.omega


def measure(s: Scenario, group: str, k: np.ndarray, X: np.ndarray) -> Measurements:
    """z_j = h_j(X_k) + (bias_j + sigma_j n_j) / c_j for the true states X (n, 12) at the
    steps k (n,) (every row measured, whether an epoch or not; see `epochs`)."""
    assert s.sensors is not None, "the scenario has no sensors section"
    cfg = s.sensors.group(group)
    k = np.asarray(k, dtype=np.int64).reshape(-1)
    X = np.asarray(X, dtype=np.float64).reshape(k.size, 12)
    gid = GROUP_IDS[group]
    m = SENSOR_GROUPS[group][1]
    n = normal(s.sensors.seed, gid, k[:, None], np.arange(m)[None, :])
    bias, sigma = np.asarray(cfg.bias), np.asarray(cfg.sigma)
    z = X[:, list(X_INDEX[group])] + (bias + sigma * n) / units(s, group)
    valid = ~(uniform(s.sensors.seed, gid, k, DROPOUT_J) < cfg.dropout)
    _, lat = sensor_steps(s, group)
    return Measurements(group, k, epoch_tau(s, k), z, valid, k + lat)


def epochs(s: Scenario, group: str, n_steps: int) -> np.ndarray:
    """The steps k < n_steps at which the group measures (k mod N_g = 0; none if disabled)."""
    assert s.sensors is not None
    if not s.sensors.group(group).enabled:
        return np.zeros(0, dtype=np.int64)
    every, _ = sensor_steps(s, group)
    return np.arange(0, n_steps, every, dtype=np.int64)


def expected_messages(s: Scenario, X: np.ndarray) -> dict[str, np.ndarray]:
    """What the state messages of steps 0..K-1 must carry given the true states X (K, 12) at
    their starts: 'valid' (K,) bits and per group its epoch and values (zero where not
    delivered): od_tau, od (K, 6), range_tau, range_eps, angles_tau, angles (K, 2)."""
    X = np.asarray(X, dtype=np.float64)
    K = X.shape[0]
    out: dict[str, np.ndarray] = {
        "valid": np.zeros(K, dtype=np.int64),
        "od_tau": np.zeros(K), "od": np.zeros((K, 6)),
        "range_tau": np.zeros(K), "range_eps": np.zeros(K),
        "angles_tau": np.zeros(K), "angles": np.zeros((K, 2)),
    }
    names = {"od": ("od_tau", "od"), "range": ("range_tau", "range_eps"),
             "angles": ("angles_tau", "angles")}
    for g in SENSOR_GROUPS:
        ks = epochs(s, g, K)
        if ks.size == 0:
            continue
        mm = measure(s, g, ks, X[ks])
        ok = mm.valid & (mm.deliver < K)
        d = mm.deliver[ok]
        out["valid"][d] |= valid_bits()[g]
        tau_name, val_name = names[g]
        out[tau_name][d] = mm.tau[ok]
        out[val_name][d] = mm.z[ok] if out[val_name].ndim == 2 else mm.z[ok, 0]
    return out
