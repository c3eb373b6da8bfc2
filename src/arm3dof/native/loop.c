/* arm3dof's native closed loop: B runs over the whole horizon in one call.
 *
 * The generated functions (codegen.py) are included below: a3_ctrl (the law) and a3_rk4
 * (one RK4 step of the plant). For each run, each control period i = 0 .. T-1: the law on
 * the sampled state gives u (recorded), the torque u - tau_d[i] is held over `substeps` RK4
 * steps, and a run whose state turns non-finite or whose speed passes max_speed diverges
 * (its samples from then on are NaN, its cost inf). Either the full record is written
 * (q, v, u, s as (B, T, n)) or only the cost J (4.25) of each run:
 *   J = trapz_t( sum_j |e_j| + w sum_j |u_j - u_j(T)| ),   e wrapped on continuous joints.
 *
 * Threads: each takes the next unsimulated run (an atomic counter) and simulates it over the
 * whole horizon, so there is no barrier per period and a thread slowed by another process
 * simply takes fewer runs. No thread waits by spinning. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include "a3_gen.c"

typedef struct {
  int B, n, T, substeps, m, G, P;
  double h, eps, max_speed, w;
  const double *t, *q_ref, *v_ref, *a_ref, *tau_d;
  int taud_rows; /* tau_d is (T, B, n) rather than (T, n) */
  const double *q0, *v0, *st0, *gains, *pc, *pp, *fv, *fs;
  int pc_stride, pp_stride, f_stride;
  const int* wrap;
  double *q_out, *v_out, *u_out, *s_out, *cost;
  int* diverged_k;
  int next;    /* the next run to simulate (atomic) */
  int failed;  /* a thread could not allocate its work arrays */
} Job;

static double wrapped(double e) {
  double y = e + M_PI;
  return (y - 2.0 * M_PI * floor(y / (2.0 * M_PI))) - M_PI;
}

static void run_one(Job* J, int b, casadi_real* w, casadi_int* iw, double* buf) {
  const int n = J->n, T = J->T;
  double* q = buf;
  double* v = q + n;
  double* st = v + n;
  double* st2 = st + J->m;
  double* u = st2 + J->m;
  double* s = u + n;
  double* uh = s + n;
  double* qn = uh + n;
  double* vn = qn + n;
  double* useq = vn + n;      /* (T, n) torques, cost mode */
  double* eabs = useq + (size_t)T * n; /* (T,) sum |e|, cost mode */
  memcpy(q, J->q0 + (size_t)b * n, sizeof(double) * n);
  memcpy(v, J->v0 + (size_t)b * n, sizeof(double) * n);
  if (J->m) memcpy(st, J->st0 + (size_t)b * J->m, sizeof(double) * J->m);
  const double* gains = J->gains + (size_t)b * J->G;
  const double* pc = J->pc + (size_t)b * J->pc_stride;
  const double* pp = J->pp + (size_t)b * J->pp_stride;
  const double* fv = J->fv + (size_t)b * J->f_stride;
  const double* fs = J->fs + (size_t)b * J->f_stride;
  const double dt = J->h / J->substeps;
  const double cfg[2] = {J->h, J->eps};
  int k_div = T;
  for (int i = 0; i < T; ++i) {
    const double* qr = J->q_ref + (size_t)i * n;
    const casadi_real* a_ctrl[9] = {q, v, st, qr, J->v_ref + (size_t)i * n,
                                    J->a_ref + (size_t)i * n, gains, pc, cfg};
    casadi_real* r_ctrl[3] = {u, s, st2};
    a3_ctrl(a_ctrl, r_ctrl, iw, w, 0);
    if (J->cost) {
      double sum = 0.0;
      for (int j = 0; j < n; ++j) {
        double e = q[j] - qr[j];
        if (J->wrap[j]) e = wrapped(e);
        sum += fabs(e);
      }
      eabs[i] = sum;
      memcpy(useq + (size_t)i * n, u, sizeof(double) * n);
    } else {
      size_t o = ((size_t)b * T + i) * n;
      memcpy(J->q_out + o, q, sizeof(double) * n);
      memcpy(J->v_out + o, v, sizeof(double) * n);
      memcpy(J->u_out + o, u, sizeof(double) * n);
      if (J->s_out) memcpy(J->s_out + o, s, sizeof(double) * n);
    }
    if (i == T - 1) break;
    if (J->m) memcpy(st, st2, sizeof(double) * J->m);
    const double* td = J->tau_d == NULL ? NULL
                       : J->tau_d + ((size_t)i * (J->taud_rows ? J->B : 1) +
                                     (J->taud_rows ? b : 0)) * n;
    for (int j = 0; j < n; ++j) uh[j] = td ? u[j] - td[j] : u[j];
    for (int k = 0; k < J->substeps; ++k) {
      const casadi_real* a_rk[7] = {q, v, uh, &dt, pp, fv, fs};
      casadi_real* r_rk[2] = {qn, vn};
      a3_rk4(a_rk, r_rk, iw, w, 0);
      memcpy(q, qn, sizeof(double) * n);
      memcpy(v, vn, sizeof(double) * n);
    }
    int bad = 0;
    for (int j = 0; j < n; ++j)
      if (!isfinite(q[j]) || !isfinite(v[j]) || fabs(v[j]) > J->max_speed) bad = 1;
    if (bad) {
      k_div = i + 1;
      break;
    }
  }
  J->diverged_k[b] = k_div;
  if (J->cost) {
    if (k_div < T) {
      J->cost[b] = INFINITY;
      return;
    }
    const double* uT = useq + (size_t)(T - 1) * n;
    double total = 0.0, prev = 0.0;
    for (int i = 0; i < T; ++i) {
      double du = 0.0;
      for (int j = 0; j < n; ++j) du += fabs(useq[(size_t)i * n + j] - uT[j]);
      double f = eabs[i] + J->w * du;
      if (i > 0) total += (J->t[i] - J->t[i - 1]) * (0.5 * (f + prev));
      prev = f;
    }
    J->cost[b] = isfinite(total) ? total : INFINITY;
  } else if (k_div < T) {
    for (int i = k_div; i < T; ++i) {
      size_t o = ((size_t)b * T + i) * n;
      for (int j = 0; j < n; ++j) {
        J->q_out[o + j] = J->v_out[o + j] = J->u_out[o + j] = NAN;
        if (J->s_out) J->s_out[o + j] = NAN;
      }
    }
  }
}

static void* worker(void* arg) {
  Job* J = (Job*)arg;
  casadi_int sz_arg, sz_res, sz_iw, sz_w, a2, r2, iw2, w2;
  a3_ctrl_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  a3_rk4_work(&a2, &r2, &iw2, &w2);
  if (iw2 > sz_iw) sz_iw = iw2;
  if (w2 > sz_w) sz_w = w2;
  size_t nbuf = (size_t)9 * J->n + 2 * (size_t)J->m +
                (J->cost ? (size_t)J->T * J->n + J->T : 0);
  casadi_real* w = (casadi_real*)malloc(sizeof(casadi_real) * (size_t)(sz_w + 1));
  casadi_int* iw = (casadi_int*)malloc(sizeof(casadi_int) * (size_t)(sz_iw + 1));
  double* buf = (double*)malloc(sizeof(double) * (nbuf + 1));
  if (w == NULL || iw == NULL || buf == NULL) {
    __atomic_store_n(&J->failed, 1, __ATOMIC_SEQ_CST);
  } else {
    for (;;) {
      int b = __atomic_fetch_add(&J->next, 1, __ATOMIC_SEQ_CST);
      if (b >= J->B) break;
      run_one(J, b, w, iw, buf);
    }
  }
  free(w);
  free(iw);
  free(buf);
  return NULL;
}

/* Returns 0, or 1 when work arrays or threads could not be had. */
int a3_loop(int B, int n, int T, int substeps, int m, int G, double h, double eps,
            double max_speed, double w, const double* t, const double* q_ref,
            const double* v_ref, const double* a_ref, const double* tau_d, int taud_rows,
            const double* q0, const double* v0,
            const double* st0, const double* gains, const double* pc, int pc_stride,
            const double* pp, int pp_stride, const double* fv, const double* fs,
            int f_stride, const int* wrap, double* q_out, double* v_out, double* u_out,
            double* s_out, double* cost, int* diverged_k, int threads) {
  Job J = {B, n, T, substeps, m, G, 0, h, eps, max_speed, w, t, q_ref, v_ref, a_ref, tau_d,
           taud_rows, q0, v0, st0, gains, pc, pp, fv, fs, pc_stride, pp_stride, f_stride, wrap,
           q_out, v_out, u_out, s_out, cost, diverged_k, 0, 0};
  if (threads > B) threads = B;
  if (threads < 1) threads = 1;
  pthread_t* tid = (pthread_t*)malloc(sizeof(pthread_t) * (size_t)threads);
  if (tid == NULL) return 1;
  int started = 0;
  for (int i = 1; i < threads; ++i) {
    if (pthread_create(&tid[i], NULL, worker, &J) != 0) break;
    ++started;
  }
  worker(&J);
  for (int i = 1; i <= started; ++i) pthread_join(tid[i], NULL);
  free(tid);
  return J.failed;
}

int a3_nv(void) { return A3_NV; }
