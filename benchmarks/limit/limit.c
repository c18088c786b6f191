/* The speed limit of vlyap's fixed-step algorithm on this CPU: the 2-DOF (paper eq. 1), 3-DOF
 * (eq. 2) and 5-DOF (eq. 3: state [vy, w, vx, wf, wr], with wheel spin) single-track models with
 * the slip angles of eq. (7) (sgn factors, low-speed floor v_eps), for the 5-DOF model the slip
 * ratios of eqs. (5)-(6) (the floored denominator max(|wheel Re|, |v|, v_eps)) and the combined
 * slip of eq. (8) (Pacejka's cos(atan) weights), the magic formula of eq. (4), their exact
 * Jacobians, classical RK4 of x' = f(x) and Q' = J(x) Q at the fixed step dt, modified
 * Gram-Schmidt every step and the logs of its norms (eq. 9), exactly as vlyap_taichi's lane kernel
 * (vlyap_taichi/models/dof2.py, dof3.py, dof5.py, _vehicle.py, tyres.py), written in C with one
 * vector of points per quantity (8 lanes with AVX-512, 4 with AVX2; GCC vector extensions) and
 * glibc's vector libm (libmvec: _ZGVeN8v_atan / _ZGVdN4v_atan, and sin, cos, log). Steering
 * delta enters through cos_d, sin_d and the slip angle as in vlyap, but without vlyap's switch
 * landing (the step loop's frozen sides): f takes sgn(v_xf), sgn(vx) of the current state, which
 * is vlyap's arithmetic where f does not jump, i.e. at delta = 0 (the paper grid).
 * Loop-invariant reciprocals (1/m, 1/Iz, 1/J) are hoisted as in vlyap's models. The operations
 * are vlyap's, in its order; the exponents differ from vlyap's by rounding only (libmvec's atan,
 * sin, cos, log against vlyap's own; GCC fuses multiply-adds, which vlyap's kernels do not).
 *
 * Build (benchmarks/run.py does this at benchmark time):
 *   cc -O3 -march=native -mprefer-vector-width=512 -fopenmp limit.c -o limit -lmvec -lm
 * Run: limit IN OUT. IN (float64, native order): dof (2, 3 or 5), N, steps, dt, threads, the 35
 * parameters of the enum below (vlyap's parameter vector, by name: LIMIT_PARAMS in __init__.py;
 * the 2-/3-DOF models read the first 17), then N*dof initial states (row-major).
 * OUT (float64): kernel seconds (wall clock of the parallel step loop), then the N*dof
 * exponents [1/s] (sum of ln of the norms / (steps dt)).
 */
#include <immintrin.h>
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* Lanes per block: the CPU's vector width in doubles (8 with AVX-512, 4 with AVX2), or -DLANES=k
 * for a multiple of it (several vectors per quantity, the calls split into native halves). */
#if defined(__AVX512F__)
#define VW 8
typedef __m512d vnat;
#define MVEC(f) _ZGVeN8v_##f
static inline vnat nat_sqrt(vnat x) { return _mm512_sqrt_pd(x); }
#elif defined(__AVX2__)
#define VW 4
typedef __m256d vnat;
#define MVEC(f) _ZGVdN4v_##f
static inline vnat nat_sqrt(vnat x) { return _mm256_sqrt_pd(x); }
#else
#error "limit.c needs AVX2 or AVX-512 (compile with -march=native on such a CPU)"
#endif
#ifndef LANES
#define LANES VW
#endif
#define W LANES
#if W % VW != 0
#error "LANES must be a multiple of the vector width"
#endif
typedef double vd __attribute__((vector_size(8 * W)));
typedef long long vl __attribute__((vector_size(8 * W)));

vnat MVEC(atan)(vnat);
vnat MVEC(sin)(vnat);
vnat MVEC(cos)(vnat);
vnat MVEC(log)(vnat);

/* f applied to each native-width part of x */
static inline __attribute__((always_inline)) vd split(vnat (*f)(vnat), vd x) {
    vd r;
    for (int k = 0; k < W / VW; k++) {
        vnat h;
        memcpy(&h, (double *)&x + k * VW, sizeof h);
        h = f(h);
        memcpy((double *)&r + k * VW, &h, sizeof h);
    }
    return r;
}
static inline vd vatan(vd x) { return split(MVEC(atan), x); }
static inline vd vsin(vd x) { return split(MVEC(sin), x); }
static inline vd vcos(vd x) { return split(MVEC(cos), x); }
static inline vd vlog(vd x) { return split(MVEC(log), x); }
static inline vd vsqrt(vd x) { return split(nat_sqrt, x); }
static inline vd vabs(vd x) { return (vd)((vl)x & ((vl){} + 0x7fffffffffffffffLL)); }
static inline vd bc(double a) { return (vd){} + a; }
/* m ? a : b lane-wise, m a comparison result (all bits set where true) */
static inline vd sel(vl m, vd a, vd b) { return (vd)(((vl)a & m) | ((vl)b & ~m)); }
/* a sgn(x), sgn(0) = +1: a with its sign flipped where x < 0 */
static inline vd with_sign_of(vd a, vd x) { return sel(x >= 0.0, a, -a); }

/* The input's parameters, in this order (LIMIT_PARAMS in __init__.py: vlyap's names): the 2-/3-DOF
 * models' 17 (the lateral magic formula's B, C, D, E per axle), then what the 5-DOF model adds:
 * wheel inertia J and radius Re, drive torques Tdf, Tdr, drag coefficients kx, ky, the
 * longitudinal magic formula per axle and the combined-slip coefficients of eq. (8). */
enum { P_M, P_IZ, P_LF, P_LR, P_VX, P_DELTA, P_CD, P_SD, P_VEPS,
       P_BF, P_CF, P_DF, P_EF, P_BR, P_CR, P_DR, P_ER,
       P_J, P_RE, P_TDF, P_TDR, P_KX, P_KY,
       P_BFX, P_CFX, P_DFX, P_EFX, P_BRX, P_CRX, P_DRX, P_ERX,
       P_RX1, P_RX2, P_RY1, P_RY2, NPAR };

typedef struct {
    double inv_m, inv_iz, lf, lr, vx, delta, cd, sd, veps, B[2], C[2], D[2], E[2];
    /* 5-DOF only: 1/J, Re, torques, drag, longitudinal B, C, D, E per axle, eq. (8)'s r's */
    double inv_jw, re, tdf, tdr, kx, ky, Bx[2], Cx[2], Dx[2], Ex[2], rx1, rx2, ry1, ry2;
} par_t;

/* Y = D sin(C atan(Bx - E(Bx - atan Bx))) and dY/dx (eq. 4), coefficients B, C, D, E */
static inline void magic_coef(vd x, double Bc, double Cc, double Dc, double Ec, vd *Y, vd *dY) {
    vd B = bc(Bc), C = bc(Cc), D = bc(Dc), E = bc(Ec);
    vd bx = B * x;
    vd phi = bx - E * (bx - vatan(bx));
    vd th = C * vatan(phi);
    vd dphi = B * (1.0 - E + E / (1.0 + bx * bx));
    *Y = D * vsin(th);
    *dY = D * C * vcos(th) * dphi / (1.0 + phi * phi);
}
/* the lateral (slip angle x [rad]) magic formula of axle ax (0 front, 1 rear) */
static inline void magic(vd x, const par_t *p, int ax, vd *Y, vd *dY) {
    magic_coef(x, p->B[ax], p->C[ax], p->D[ax], p->E[ax], Y, dY);
}

/* the slip angles of eq. (7) (sgn(v_xf), sgn(vx) factors, the floor v~x = sgn(vx) v_eps where
 * |vx| < v_eps), the front wheel's speed v_xf along its axis (eq. 6) and the angles' gradients
 * over (vy, w, vx) */
static inline __attribute__((always_inline)) void slip_angles(vd vy, vd w, vd vx, const par_t *p, vd *af, vd *ar,
                                                              vd *vxf_out, vd *daf, vd *dar) {
    vd lf = bc(p->lf), lr = bc(p->lr), cd = bc(p->cd), sd = bc(p->sd), eps = bc(p->veps);
    vl small = vabs(vx) < eps;
    vd vt = sel(small, with_sign_of(eps, vx), vx);
    vd dvt = sel(small, bc(0.0), bc(1.0));
    vd vxf = vx * cd + (vy + lf * w) * sd;
    vd uf = (vy + lf * w) / vt, ur = (vy - lr * w) / vt;
    vd gf = with_sign_of(1.0 / ((1.0 + uf * uf) * vt), vxf);
    vd gr = with_sign_of(1.0 / ((1.0 + ur * ur) * vt), vx);
    *af = with_sign_of(p->delta - vatan(uf), vxf);
    *ar = with_sign_of(-vatan(ur), vx);
    *vxf_out = vxf;
    daf[0] = -gf, daf[1] = -gf * lf, daf[2] = gf * uf * dvt;
    dar[0] = -gr, dar[1] = gr * lr, dar[2] = gr * ur * dvt;
}

/* f and J (row-major n x n) of the n = 2 or 3 model for W lanes */
static inline __attribute__((always_inline)) void rhs(int n, const vd *X, const par_t *p, vd *F, vd *J) {
    vd vy = X[0], w = X[1];
    vd vx = n == 3 ? X[2] : bc(p->vx);
    vd lf = bc(p->lf), lr = bc(p->lr), cd = bc(p->cd), sd = bc(p->sd);
    vd af, ar, vxf, daf[3], dar[3];
    slip_angles(vy, w, vx, p, &af, &ar, &vxf, daf, dar);
    vd Fsf, kf, Fsr, kr;
    magic(af, p, 0, &Fsf, &kf);
    magic(ar, p, 1, &Fsr, &kr);
    vd im = bc(p->inv_m), iz = bc(p->inv_iz);
    F[0] = -vx * w + (Fsf * cd + Fsr) * im;
    F[1] = (Fsf * cd * lf - Fsr * lr) * iz;
    for (int j = 0; j < n; j++) {
        vd dff = kf * daf[j], dfr = kr * dar[j];
        J[0 * n + j] = (dff * cd + dfr) * im;
        J[1 * n + j] = (dff * cd * lf - dfr * lr) * iz;
        if (n == 3) J[2 * n + j] = -dff * sd * im;
    }
    J[0 * n + 1] -= vx;
    if (n == 3) {
        F[2] = vy * w - Fsf * sd * im;
        J[0 * 3 + 2] -= w;
        J[2 * 3 + 0] += w;
        J[2 * 3 + 1] += vy;
    }
}

/* ---- the 5-DOF model (eq. 3), as vlyap_taichi/models/dof5.py's rhs_5dof_lanes ---- */

/* kappa [-] of eq. (5), (wheel Re - v) / max(|wheel Re|, |v|, v_eps), and d kappa/d wheel [s/rad],
 * d kappa/d v [s/m] (v the wheel-centre speed of eq. 6), as tyres.slip_ratio: the denominator is
 * |wheel Re| where it is >= |v| and >= v_eps, else |v| where that is >= v_eps, else v_eps */
static inline void slip_ratio(vd wheel, vd v, const par_t *p, vd *k, vd *dk_dw, vd *dk_dv) {
    vd Re = bc(p->re), eps = bc(p->veps);
    vd u = wheel * Re, au = vabs(u), av = vabs(v);
    vl use_u = (au >= av) & (au >= eps);
    vl use_v = ~use_u & (av >= eps);
    vd den = sel(use_u, au, sel(use_v, av, eps));
    vd dden_dw = sel(use_u, with_sign_of(Re, u), bc(0.0));
    vd dden_dv = sel(use_v, with_sign_of(bc(1.0), v), bc(0.0));
    vd inv = 1.0 / den;
    *k = (u - v) * inv;
    *dk_dw = (Re - *k * dden_dw) * inv;
    *dk_dv = (-1.0 - *k * dden_dv) * inv;
}

/* Pacejka's combined-slip weight G = cos(atan(Bg a)), Bg = r1 cos(atan(r2 b)) (eq. 8), written
 * with cos(atan(x)) = 1/sqrt(1 + x^2) as tyres.combined_weight, and dG/da, dG/db */
static inline void combined_weight(vd a, vd b, double r1c, double r2c, vd *G, vd *dG_da, vd *dG_db) {
    vd r1 = bc(r1c), r2 = bc(r2c);
    vd s = 1.0 + (r2 * b) * (r2 * b);
    vd inv_sqrt_s = 1.0 / vsqrt(s);
    vd Bg = r1 * inv_sqrt_s;
    vd q = Bg * a;
    vd g = 1.0 / vsqrt(1.0 + q * q);
    vd g3q = g * g * g * q;
    vd dBg_db = -r1 * r2 * r2 * b * inv_sqrt_s / s;
    *G = g;
    *dG_da = -g3q * Bg;
    *dG_db = -g3q * a * dBg_db;
}

/* One axle under combined slip (eqs. 4 and 8, as _vehicle.combined_axle_forces) at the slip angle
 * alpha and slip ratio kappa: F_l = F_l0 Gx, F_s = F_s0 Gy [N] and the factors of their gradients,
 * grad F_l = cl_k grad kappa + cl_a grad alpha, grad F_s = cs_a grad alpha + cs_k grad kappa. */
typedef struct { vd Fl, Fs, cl_k, cl_a, cs_a, cs_k; } axle_t;
static inline axle_t axle_forces(vd alpha, vd kappa, const par_t *p, int ax) {
    vd Fs0, dFs0, Fl0, dFl0, Gx, dGx_da, dGx_dk, Gy, dGy_dk, dGy_da;
    magic(alpha, p, ax, &Fs0, &dFs0);                                          /* lateral, eq. (4) */
    magic_coef(kappa, p->Bx[ax], p->Cx[ax], p->Dx[ax], p->Ex[ax], &Fl0, &dFl0);  /* longitudinal */
    combined_weight(alpha, kappa, p->rx1, p->rx2, &Gx, &dGx_da, &dGx_dk);
    combined_weight(kappa, alpha, p->ry1, p->ry2, &Gy, &dGy_dk, &dGy_da);
    return (axle_t){Fl0 * Gx, Fs0 * Gy, dFl0 * Gx + Fl0 * dGx_dk, Fl0 * dGx_da, dFs0 * Gy + Fs0 * dGy_da, Fs0 * dGy_dk};
}

/* out = c1 g1 + c2 g2 over the 5 state columns, g1's and g2's structural zeros left out (bit j
 * of nz1, nz2 set where column j of g1, g2 may be nonzero; vlyap adds the products with those
 * zeros, which changes no value) */
static inline __attribute__((always_inline)) void grad2(vd c1, const vd *g1, unsigned nz1, vd c2, const vd *g2, unsigned nz2, vd *out) {
    for (int j = 0; j < 5; j++) {
        int a = nz1 >> j & 1, b = nz2 >> j & 1;
        out[j] = a && b ? c1 * g1[j] + c2 * g2[j] : a ? c1 * g1[j] : b ? c2 * g2[j] : bc(0.0);
    }
}
#define NZ_ALPHA 0x07u  /* slip angles: (vy, w, vx) */
#define NZ_KF 0x0fu     /* front slip ratio: (vy, w, vx, wf) */
#define NZ_KR 0x14u     /* rear slip ratio: (vx, wr) */

/* f = [dvy/dt, dw/dt, dvx/dt, dwf/dt, dwr/dt] of eq. (3) and J (row-major 5 x 5) for W lanes */
static inline __attribute__((always_inline)) void rhs5(const vd *X, const par_t *p, vd *F, vd *J) {
    vd vy = X[0], w = X[1], vx = X[2], wf = X[3], wr = X[4];
    vd lf = bc(p->lf), lr = bc(p->lr), cd = bc(p->cd), sd = bc(p->sd);
    vd im = bc(p->inv_m), iz = bc(p->inv_iz), Re = bc(p->re), kx = bc(p->kx), ky = bc(p->ky);
    /* slip angles (eq. 7) and their gradients over (vy, w, vx), as the 2-/3-DOF rhs */
    vd af, ar, vxf, daf[5], dar[5];
    slip_angles(vy, w, vx, p, &af, &ar, &vxf, daf, dar);
    daf[3] = daf[4] = dar[3] = dar[4] = bc(0.0);
    /* slip ratios (eq. 5) at the wheel-centre speeds v_xf (front) and vx (rear) */
    vd kf, dkf_dw, dkf_dv, kr, dkr_dw, dkr_dv;
    slip_ratio(wf, vxf, p, &kf, &dkf_dw, &dkf_dv);
    slip_ratio(wr, vx, p, &kr, &dkr_dw, &dkr_dv);
    vd dkf[5] = {dkf_dv * sd, dkf_dv * lf * sd, dkf_dv * cd, dkf_dw};
    vd dkr[5] = {[2] = dkr_dv, [4] = dkr_dw};
    /* combined-slip axle forces (eqs. 4, 8) and their gradients */
    axle_t fa = axle_forces(af, kf, p, 0), ra = axle_forces(ar, kr, p, 1);  /* front, rear */
    vd dFlf[5], dFsf[5], dFlr[5], dFsr[5];
    grad2(fa.cl_k, dkf, NZ_KF, fa.cl_a, daf, NZ_ALPHA, dFlf);
    grad2(fa.cs_a, daf, NZ_ALPHA, fa.cs_k, dkf, NZ_KF, dFsf);
    grad2(ra.cl_k, dkr, NZ_KR, ra.cl_a, dar, NZ_ALPHA, dFlr);
    grad2(ra.cs_a, dar, NZ_ALPHA, ra.cs_k, dkr, NZ_KR, dFsr);
    /* eq. (3): the front axle's forces turned by delta into the body frame, aerodynamic drag
     * k |v| v, wheel spin from drive torque minus Re F_l */
    vd Fy_f = fa.Fl * sd + fa.Fs * cd;  /* front axle force along the body's y axis */
    vd mrj = bc(-p->re * p->inv_jw);   /* -Re / J, as vlyap's -Re * inv_Jw */
    F[0] = -vx * w + (Fy_f + ra.Fs - ky * vy * vabs(vy)) * im;
    F[1] = (Fy_f * lf - ra.Fs * lr) * iz;
    F[2] = vy * w + (fa.Fl * cd - fa.Fs * sd + ra.Fl - kx * vx * vabs(vx)) * im;
    F[3] = (p->tdf - Re * fa.Fl) * p->inv_jw;
    F[4] = (p->tdr - Re * ra.Fl) * p->inv_jw;
    for (int j = 0; j < 5; j++) {
        vd dFy_f = sd * dFlf[j] + cd * dFsf[j];
        J[0 * 5 + j] = im * (dFy_f + dFsr[j]);
        J[1 * 5 + j] = iz * (lf * dFy_f - lr * dFsr[j]);
        J[2 * 5 + j] = im * (cd * dFlf[j] - sd * dFsf[j] + dFlr[j]);
        J[3 * 5 + j] = mrj * dFlf[j];  /* column 4 (wr): 0 */
        J[4 * 5 + j] = mrj * dFlr[j];  /* column 3 (wf): 0 */
    }
    J[0 * 5 + 0] -= 2.0 * ky * vabs(vy) * im;
    J[0 * 5 + 1] -= vx;
    J[0 * 5 + 2] -= w;
    J[2 * 5 + 0] += w;
    J[2 * 5 + 1] += vy;
    J[2 * 5 + 2] -= 2.0 * kx * vabs(vx) * im;
}

/* whether J[a][c] of the n-state model is a structural zero (the 5-DOF wheels do not couple:
 * dwf'/dwr = dwr'/dwf = 0), left out of J Q */
static inline int jac_zero(int n, int a, int c) { return n == 5 && ((a == 3 && c == 4) || (a == 4 && c == 3)); }

/* the largest model dimension (5-DOF) */
#define NMAX 5

/* advance one block of W points of the n-state model (n = 2, 3 or 5) by `steps` RK4 steps;
 * lg += ln of the Gram-Schmidt norms */
static inline __attribute__((always_inline)) void block(int n, long steps, double dt, const par_t *p, vd *X, vd *Q, vd *lg) {
    const int nn = n * n;
    for (long s = 0; s < steps; s++) {
        vd Xs[NMAX], Qs[NMAX * NMAX], dX[NMAX], dQ[NMAX * NMAX], F[NMAX], J[NMAX * NMAX], K[NMAX * NMAX];
        for (int a = 0; a < n; a++) dX[a] = bc(0.0);
        for (int r = 0; r < nn; r++) dQ[r] = bc(0.0);
        memcpy(Xs, X, sizeof(vd) * n);
        memcpy(Qs, Q, sizeof(vd) * nn);
        for (int st = 0; st < 4; st++) {
            if (n == 5) rhs5(Xs, p, F, J);
            else rhs(n, Xs, p, F, J);
            for (int a = 0; a < n; a++)  /* K = J Q, each sum left to right (eq. 9's Q' = J Q) */
                for (int b = 0; b < n; b++) {
                    vd acc = J[a * n] * Qs[b];
                    for (int c = 1; c < n; c++)
                        if (!jac_zero(n, a, c)) acc += J[a * n + c] * Qs[c * n + b];
                    K[a * n + b] = acc;
                }
            double wgt = (st == 1 || st == 2) ? 1.0 / 3.0 : 1.0 / 6.0;
            double c = st >= 2 ? dt : 0.5 * dt;
            for (int a = 0; a < n; a++) { dX[a] += wgt * F[a]; Xs[a] = X[a] + c * F[a]; }
            for (int r = 0; r < nn; r++) { dQ[r] += wgt * K[r]; Qs[r] = Q[r] + c * K[r]; }
        }
        for (int a = 0; a < n; a++) X[a] += dt * dX[a];
        for (int r = 0; r < nn; r++) Q[r] += dt * dQ[r];
        for (int j = 0; j < n; j++) {  /* modified Gram-Schmidt on the columns */
            vd s2 = Q[j] * Q[j];
            for (int r = 1; r < n; r++) s2 += Q[r * n + j] * Q[r * n + j];
            vd nrm = vsqrt(s2);
            lg[j] += vlog(nrm);
            vd inv = 1.0 / nrm;
            for (int r = 0; r < n; r++) Q[r * n + j] *= inv;
            for (int k = j + 1; k < n; k++) {
                vd dot = Q[j] * Q[k];
                for (int r = 1; r < n; r++) dot += Q[r * n + j] * Q[r * n + k];
                for (int r = 0; r < n; r++) Q[r * n + k] -= dot * Q[r * n + j];
            }
        }
    }
}

/* the three models with n a compile-time constant, so every loop over rows unrolls */
static void block2(long steps, double dt, const par_t *p, vd *X, vd *Q, vd *lg) { block(2, steps, dt, p, X, Q, lg); }
static void block3(long steps, double dt, const par_t *p, vd *X, vd *Q, vd *lg) { block(3, steps, dt, p, X, Q, lg); }
static void block5(long steps, double dt, const par_t *p, vd *X, vd *Q, vd *lg) { block(5, steps, dt, p, X, Q, lg); }

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: limit IN OUT\n"); return 2; }
    FILE *f = fopen(argv[1], "rb");
    if (!f) { perror(argv[1]); return 2; }
    double head[5 + NPAR];
    if (fread(head, sizeof(double), 5 + NPAR, f) != 5 + NPAR) { fprintf(stderr, "short input\n"); return 2; }
    int n = (int)head[0];
    long N = (long)head[1], steps = (long)head[2];
    double dt = head[3];
    int threads = (int)head[4];
    const double *q = head + 5;
    if (n != 2 && n != 3 && n != 5) { fprintf(stderr, "dof must be 2, 3 or 5\n"); return 2; }
    par_t p = {1.0 / q[P_M], 1.0 / q[P_IZ], q[P_LF], q[P_LR], q[P_VX], q[P_DELTA], q[P_CD], q[P_SD], q[P_VEPS],
               {q[P_BF], q[P_BR]}, {q[P_CF], q[P_CR]}, {q[P_DF], q[P_DR]}, {q[P_EF], q[P_ER]},
               1.0 / q[P_J], q[P_RE], q[P_TDF], q[P_TDR], q[P_KX], q[P_KY],
               {q[P_BFX], q[P_BRX]}, {q[P_CFX], q[P_CRX]}, {q[P_DFX], q[P_DRX]}, {q[P_EFX], q[P_ERX]},
               q[P_RX1], q[P_RX2], q[P_RY1], q[P_RY2]};
    double *x0 = malloc(sizeof(double) * N * n), *out = malloc(sizeof(double) * (1 + N * n));
    if (fread(x0, sizeof(double), N * n, f) != (size_t)(N * n)) { fprintf(stderr, "short states\n"); return 2; }
    fclose(f);
    long nb = (N + W - 1) / W;
    if (threads > 0) omp_set_num_threads(threads);
    double t0 = now();
#pragma omp parallel
    {
    _mm_setcsr(_mm_getcsr() | 0x8040);  /* flush-to-zero and denormals-are-zero, as Taichi's CPU code runs */
#pragma omp for schedule(dynamic, 4)
    for (long b = 0; b < nb; b++) {
        vd X[NMAX], Q[NMAX * NMAX], lg[NMAX];
        for (int a = 0; a < n; a++)
            for (int l = 0; l < W; l++) {
                long i = b * W + l < N ? b * W + l : N - 1;  /* the last point repeated to fill */
                X[a][l] = x0[i * n + a];
            }
        for (int r = 0; r < n * n; r++) Q[r] = bc(r / n == r % n ? 1.0 : 0.0);
        for (int a = 0; a < n; a++) lg[a] = bc(0.0);
        (n == 2 ? block2 : n == 3 ? block3 : block5)(steps, dt, &p, X, Q, lg);
        for (int l = 0; l < W && b * W + l < N; l++)
            for (int a = 0; a < n; a++) out[1 + (b * W + l) * n + a] = lg[a][l] / (steps * dt);
    }
    }
    out[0] = now() - t0;
    f = fopen(argv[2], "wb");
    if (!f || fwrite(out, sizeof(double), 1 + N * n, f) != (size_t)(1 + N * n)) { perror(argv[2]); return 2; }
    fclose(f);
    return 0;
}
