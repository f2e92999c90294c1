/*
 * ctf_dims.h - sizes and matrix layout of the flight software core.
 *
 * State (docs/model.md §1, Eq. 33), 0-based:
 *   X = [x, y, z, alpha, beta, eps, x', y', z', alpha', beta', eps'],  ' = d/dtau,
 *   x = X/l, eps = Ld/l (l in metres), tau = omega t.
 * Controls: U (CTF_NU real, docs/model.md §3) and the auxiliary v (CTF_NV, design model
 * only); M = [U; v] (CTF_NM) is the input of the indirect robust design (docs/control.md §1).
 *
 * Layout, stated once for the whole core: every matrix is a fixed-size C array, row-major,
 * A[i][j] = row i, column j. Vectors are plain arrays. No heap anywhere.
 */
#ifndef CTF_DIMS_H
#define CTF_DIMS_H

#define CTF_NX 12 /* states */
#define CTF_NU 6  /* real controls U */
#define CTF_NV 12 /* auxiliary controls v */
#define CTF_NM 18 /* CTF_NU + CTF_NV */

/* State indices */
#define CTF_IX_X 0
#define CTF_IX_Y 1
#define CTF_IX_Z 2
#define CTF_IX_ALPHA 3
#define CTF_IX_BETA 4
#define CTF_IX_EPS 5
#define CTF_IX_XD 6
#define CTF_IX_YD 7
#define CTF_IX_ZD 8
#define CTF_IX_ALPHAD 9
#define CTF_IX_BETAD 10
#define CTF_IX_EPSD 11

/* A C99 compile-time assertion at file scope (C99 has no _Static_assert): an array type
 * of negative size when cond is false; name makes the typedef unique in a translation unit. */
#define CTF_STATIC_ASSERT(cond, name) typedef char ctf_static_assert_##name[(cond) ? 1 : -1]

#endif /* CTF_DIMS_H */
