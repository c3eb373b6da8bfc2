/* arm3dof's native closed loop: B runs over the whole horizon in one call.
 *
 * The generated functions (codegen.py, simd.py) are included below: a3_ctrl (the law) and
 * a3_rk4 (one RK4 step of the plant), each on A3_LANES runs at once (one lane per run, the
 * lanes of a value next to each other). For each run, each control period i = 0 .. T-1: the
 * law on the sampled state gives u (recorded), the torque u - tau_d[i] is held over
 * `substeps` RK4 steps, and a run whose state turns non-finite or whose speed passes
 * max_speed diverges (its samples from then on are NaN, its cost inf; its lane is parked at
 * the initial state). Either the full record is written (q, v, u, s as (B, T, n)) or only
 * the cost J (4.25) of each run:
 *   J = trapz_t( sum_j |e_j| + w sum_j |u_j - u_j(T)| ),   e wrapped on continuous joints,
 * summed in time order as arm3dof.metrics does.
 *
 * Threads: each takes the next group of A3_LANES runs (an atomic counter) and simulates it
 * over the whole horizon, so there is no barrier per period and a thread slowed by another
 * process simply takes fewer groups. No thread waits by spinning. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include "a3_gen.c"

#define L A3_LANES

/* The problem (A3Problem) and the work buffer (A3Work, a3_work_size, a3_work_carve) are
 * declared in a3_gen.c, generated from one description (interface.py). */
typedef struct {
  const A3Problem* p;
  int next;    /* the next group to simulate (atomic) */
  int failed;  /* a thread could not allocate its work arrays */
} Job;

static double wrapped(double e) {
  double y = e + M_PI;
  return (y - 2.0 * M_PI * floor(y / (2.0 * M_PI))) - M_PI;
}

/* lanes of x (k values per run, stride k in src) from the runs of the group */
static void gather(double* dst, const double* src, int k, int stride, const int* run) {
  for (int l = 0; l < L; ++l)
    for (int j = 0; j < k; ++j) dst[j * L + l] = src[(size_t)run[l] * stride + j];
}

static void run_group(const A3Problem* J, int g, double* buf) {
  const int n = J->n, T = J->T, m = J->m;
  int run[L], valid[L], done[L];
  for (int l = 0; l < L; ++l) {
    int b = g * L + l;
    valid[l] = b < J->B;
    run[l] = valid[l] ? b : J->B - 1; /* padding lanes repeat the last run, unrecorded */
    done[l] = T;
  }
  A3Work W;
  a3_work_carve(&W, buf, J);
  double *q = W.q, *v = W.v, *st = W.st, *st2 = W.st2, *u = W.u, *s = W.s, *uh = W.uh;
  double *qn = W.qn, *vn = W.vn, *qr = W.qr, *vr = W.vr, *ar = W.ar, *gains = W.gains;
  double *pp = W.pp, *fv = W.fv, *fs = W.fs, *cfg = W.cfg, *dt = W.dt, *useq = W.useq;
  double *eabs = W.eabs, *trig = W.trig;
  gather(q, J->q0, n, n, run);
  gather(v, J->v0, n, n, run);
  if (m) gather(st, J->st0, m, m, run);
  if (J->G) gather(gains, J->gains, J->G, J->G, run);
  gather(pp, J->pp, J->P, J->pp_stride, run);
  gather(fv, J->fv, n, J->f_stride, run);
  gather(fs, J->fs, n, J->f_stride, run);
  for (int l = 0; l < L; ++l) {
    cfg[l] = J->h;
    cfg[L + l] = J->eps;
    dt[l] = J->h / J->substeps;
  }
  for (int i = 0; i < T; ++i) {
    const double *qi = J->q_ref + (size_t)i * n, *vi = J->v_ref + (size_t)i * n;
    const double* ai = J->a_ref + (size_t)i * n;
    for (int j = 0; j < n; ++j)
      for (int l = 0; l < L; ++l) {
        qr[j * L + l] = qi[j];
        vr[j * L + l] = vi[j];
        ar[j * L + l] = ai[j];
      }
    const double* a_ctrl[9] = {q, v, st, qr, vr, ar, gains, NULL, cfg};
    double* r_ctrl[4] = {u, s, st2, trig}; /* trig: the sines and cosines of q it takes */
    a3_ctrl(a_ctrl, r_ctrl);
    if (J->cost) {
      /* every lane, lanes innermost (vector code): a lane that diverged or pads the group
       * computes values nobody reads; each lane adds its joints in order, as before */
      double* ei = eabs + (size_t)i * L;
      for (int l = 0; l < L; ++l) ei[l] = 0.0;
      for (int j = 0; j < n; ++j) {
        const double* qj = q + (size_t)j * L;
        if (J->wrap[j])
          for (int l = 0; l < L; ++l) ei[l] += fabs(wrapped(qj[l] - qi[j]));
        else
          for (int l = 0; l < L; ++l) ei[l] += fabs(qj[l] - qi[j]);
      }
      memcpy(useq + (size_t)i * n * L, u, sizeof(double) * (size_t)n * L);
    } else {
      for (int l = 0; l < L; ++l) {
        if (!valid[l] || done[l] < T) continue;
        size_t o = ((size_t)run[l] * T + i) * n;
        for (int j = 0; j < n; ++j) {
          J->q_out[o + j] = q[j * L + l];
          J->v_out[o + j] = v[j * L + l];
          J->u_out[o + j] = u[j * L + l];
          if (J->s_out) J->s_out[o + j] = s[j * L + l];
        }
      }
    }
    if (i == T - 1) break;
    if (m) memcpy(st, st2, sizeof(double) * (size_t)m * L);
    const double* held = u; /* the torque held over the period: u, or u - tau_d */
    if (J->tau_d) {
      const size_t rows = J->taud_rows ? (size_t)J->B : 1;
      for (int l = 0; l < L; ++l) {
        const double* td = J->tau_d + ((size_t)i * rows + (J->taud_rows ? run[l] : 0)) * n;
        for (int j = 0; j < n; ++j) uh[j * L + l] = u[j * L + l] - td[j];
      }
      held = uh;
    }
    for (int k = 0; k < J->substeps; ++k) {
      /* the first stage of the period's first step is at q: it reads the law's sines and
       * cosines of q instead of computing them again (the same values) */
      const double* a_rk[8] = {q, v, held, dt, pp, fv, fs, k == 0 ? trig : NULL};
      double* r_rk[2] = {qn, vn};
      a3_rk4(a_rk, r_rk);
      double* tq = q; /* the step's result becomes the state: swap, no copy */
      q = qn;
      qn = tq;
      double* tv = v;
      v = vn;
      vn = tv;
    }
    int bad[L];
    for (int l = 0; l < L; ++l) bad[l] = 0;
    for (int j = 0; j < n; ++j) {
      const double *qj = q + (size_t)j * L, *vj = v + (size_t)j * L;
      for (int l = 0; l < L; ++l)
        bad[l] |= !isfinite(qj[l]) | !isfinite(vj[l]) | (fabs(vj[l]) > J->max_speed);
    }
    int running = 0;
    for (int l = 0; l < L; ++l) {
      if (done[l] < T) continue;
      if (bad[l]) { /* diverged: park the lane at its start, it is no longer recorded */
        done[l] = i + 1;
        for (int j = 0; j < n; ++j) {
          q[j * L + l] = J->q0[(size_t)run[l] * n + j];
          v[j * L + l] = J->v0[(size_t)run[l] * n + j];
        }
        for (int j = 0; j < m; ++j) st[j * L + l] = J->st0[(size_t)run[l] * m + j];
      } else if (valid[l]) {
        running = 1;
      }
    }
    if (!running) break;
  }
  double total[L];
  int finished = 0; /* a lane ran the whole horizon: every sample of every lane is stored */
  for (int l = 0; l < L; ++l) finished |= valid[l] && done[l] == T;
  if (J->cost && finished) {
    /* J of every lane at once (lanes innermost); each lane sums in time order as before */
    double prev[L], du[L];
    const double* last = useq + (size_t)(T - 1) * n * L;
    for (int l = 0; l < L; ++l) total[l] = prev[l] = 0.0;
    for (int i = 0; i < T; ++i) {
      const double* ui = useq + (size_t)i * n * L;
      for (int l = 0; l < L; ++l) du[l] = 0.0;
      for (int j = 0; j < n; ++j)
        for (int l = 0; l < L; ++l) du[l] += fabs(ui[j * L + l] - last[j * L + l]);
      const double* ei = eabs + (size_t)i * L;
      if (i > 0) {
        const double dti = J->t[i] - J->t[i - 1];
        for (int l = 0; l < L; ++l) {
          double f = ei[l] + J->w * du[l];
          total[l] += dti * (0.5 * (f + prev[l]));
          prev[l] = f;
        }
      } else {
        for (int l = 0; l < L; ++l) prev[l] = ei[l] + J->w * du[l];
      }
    }
  }
  for (int l = 0; l < L; ++l) {
    if (!valid[l]) continue;
    int b = run[l], k_div = done[l];
    J->diverged_k[b] = k_div;
    if (J->cost) {
      J->cost[b] = k_div < T || !isfinite(total[l]) ? INFINITY : total[l];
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
}

static void* worker(void* arg) {
  Job* job = (Job*)arg;
  const A3Problem* J = job->p;
  double* buf = (double*)malloc(sizeof(double) * (a3_work_size(J) + 1));
  if (buf == NULL) {
    __atomic_store_n(&job->failed, 1, __ATOMIC_SEQ_CST);
    return NULL;
  }
  const int groups = (J->B + L - 1) / L;
  for (;;) {
    int g = __atomic_fetch_add(&job->next, 1, __ATOMIC_SEQ_CST);
    if (g >= groups) break;
    run_group(J, g, buf);
  }
  free(buf);
  return NULL;
}

/* Returns 0, or 1 when work arrays could not be had. */
int a3_loop(const A3Problem* p) {
  Job J = {p, 0, 0};
  const int groups = (p->B + L - 1) / L;
  int threads = p->threads;
  if (threads > groups) threads = groups;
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

/* The law alone on A3_LANES runs (arguments as a3_ctrl's): a cached library named by the
 * trace memo (memo.py) is run once on the first sample and compared with the NumPy law
 * before a process uses it, after its declared sizes (a3_ctrl_io: the values of each of
 * the 9 inputs, then of the 3 outputs; -1 past them) were found to be the law's. */
void a3_law(const double** arg, double** res) {
  double* r[4] = {res[0], res[1], res[2], NULL}; /* the sines and cosines are not asked for */
  a3_ctrl(arg, r);
}
int a3_law_io(int i) { return i >= 0 && i < 12 ? a3_ctrl_io[i] : -1; }

/* The library's description, checked before any call (build.py): joints, lanes, the key
 * it was built for and the size of the problem struct it reads. */
int a3_nv(void) { return A3_NV; }
int a3_lanes(void) { return L; }
const char* a3_key(void) { return A3_KEY; }
int a3_problem_size(void) { return (int)sizeof(A3Problem); }
