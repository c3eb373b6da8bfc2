// arm3dof native plant step: RK4 over one control period for a batch of runs, with the
// torque held, Coulomb + viscous friction inside every stage, and Pinocchio's ABA (its
// C++ templates, compiled here) for the forward dynamics. Built on first use by
// arm3dof/native/__init__.py; the Python simulator is the reference and the tests check
// that both agree.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <omp.h>
#include <cmath>
#include <vector>

namespace pin = pinocchio;

struct Plant {
  pin::Model model;
  std::vector<pin::Data> datas;
};

extern "C" {

// Build a model from flat arrays (one entry per movable joint, in Pinocchio order):
// parents[j] (0 = universe), kinds[j] (0-2 revolute about x/y/z, 3 revolute about axes[3j..],
// 4-6 prismatic along x/y/z, 7 prismatic along axes[3j..]), placements
// [12j..] (rotation row-major, then translation), inertias[10j..] (mass, lever xyz,
// Ixx Ixy Iyy Ixz Iyz Izz about the centre of mass), gravity[3].
void* a3_plant_create(int nj, const int* parents, const int* kinds, const double* axes,
                      const double* placements, const double* inertias,
                      const double* gravity, int pool) {
  Plant* p = new Plant();
  for (int j = 0; j < nj; ++j) {
    Eigen::Matrix3d R;
    R << placements[12 * j + 0], placements[12 * j + 1], placements[12 * j + 2],
         placements[12 * j + 3], placements[12 * j + 4], placements[12 * j + 5],
         placements[12 * j + 6], placements[12 * j + 7], placements[12 * j + 8];
    Eigen::Vector3d t(placements[12 * j + 9], placements[12 * j + 10], placements[12 * j + 11]);
    Eigen::Vector3d axis(axes[3 * j], axes[3 * j + 1], axes[3 * j + 2]);
    pin::SE3 M(R, t);
    pin::JointIndex id;
    std::string name = "j" + std::to_string(j + 1);
    switch (kinds[j]) {
      case 0: id = p->model.addJoint(parents[j], pin::JointModelRX(), M, name); break;
      case 1: id = p->model.addJoint(parents[j], pin::JointModelRY(), M, name); break;
      case 2: id = p->model.addJoint(parents[j], pin::JointModelRZ(), M, name); break;
      case 3:
        id = p->model.addJoint(parents[j], pin::JointModelRevoluteUnaligned(axis), M, name);
        break;
      case 4: id = p->model.addJoint(parents[j], pin::JointModelPX(), M, name); break;
      case 5: id = p->model.addJoint(parents[j], pin::JointModelPY(), M, name); break;
      case 6: id = p->model.addJoint(parents[j], pin::JointModelPZ(), M, name); break;
      default:
        id = p->model.addJoint(parents[j], pin::JointModelPrismaticUnaligned(axis), M, name);
    }
    const double* in = inertias + 10 * j;
    Eigen::Matrix3d I;
    I << in[4], in[5], in[7], in[5], in[6], in[8], in[7], in[8], in[9];
    p->model.appendBodyToJoint(id, pin::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), I),
                               pin::SE3::Identity());
  }
  p->model.gravity.linear(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]));
  p->datas.assign(pool > 0 ? pool : 1, pin::Data(p->model));
  return p;
}

void a3_plant_destroy(void* handle) { delete static_cast<Plant*>(handle); }

// Forward dynamics a = ABA(q, v, tau) for B states (row-major (B, n) arrays).
void a3_aba(void* handle, int B, const double* q, const double* v, const double* tau,
            double* a, int threads) {
  Plant* p = static_cast<Plant*>(handle);
  const int n = p->model.nv;
  const int nt = threads < (int)p->datas.size() ? threads : (int)p->datas.size();
#pragma omp parallel for num_threads(nt) schedule(static)
  for (int b = 0; b < B; ++b) {
    pin::Data& d = p->datas[omp_get_thread_num()];
    Eigen::Map<const Eigen::VectorXd> qb(q + b * n, n), vb(v + b * n, n), tb(tau + b * n, n);
    Eigen::Map<Eigen::VectorXd>(a + b * n, n) = pin::aba(p->model, d, qb, vb, tb);
  }
}

// One control period for B runs: `substeps` classic RK4 steps of length dt with the torque
// u_held (B, n) held, friction F(v) = fv v + fs sgn(v) (or fs tanh(v/eps) if smooth) inside
// every stage. q, v (B, n) are advanced in place. Same arithmetic order as the Python path.
void a3_rk4(void* handle, int B, int substeps, double dt, const double* u_held, double* q,
            double* v, const double* fv, const double* fs, int friction, int smooth,
            double eps, int threads) {
  Plant* p = static_cast<Plant*>(handle);
  const int n = p->model.nv;
  const int nt = threads < (int)p->datas.size() ? threads : (int)p->datas.size();
  const double c[3] = {0.5 * dt, 0.5 * dt, dt};
  const double w[4] = {dt / 6, dt / 3, dt / 3, dt / 6};
#pragma omp parallel num_threads(nt)
  {
    pin::Data& d = p->datas[omp_get_thread_num()];
    Eigen::VectorXd tau(n), kq(n), kv(n), aq(n), av(n), sq(n), sv(n);
#pragma omp for schedule(static)
    for (int b = 0; b < B; ++b) {
      Eigen::Map<Eigen::VectorXd> qb(q + b * n, n), vb(v + b * n, n);
      const double* ub = u_held + b * n;
      for (int st = 0; st < substeps; ++st) {
        sq = qb;
        sv = vb;
        for (int i = 0; i < 4; ++i) {
          if (i > 0) {
            sq.noalias() = qb + kq * c[i - 1];
            sv.noalias() = vb + kv * c[i - 1];
          }
          for (int j = 0; j < n; ++j) {
            if (friction) {
              const double sg = smooth ? std::tanh(sv[j] / eps)
                                       : (sv[j] > 0 ? 1.0 : (sv[j] < 0 ? -1.0 : 0.0));
              tau[j] = (ub[j] - sg * fs[j]) - sv[j] * fv[j];
            } else {
              tau[j] = ub[j];
            }
          }
          kq = sv;
          kv = pin::aba(p->model, d, sq, sv, tau);
          if (i == 0) {
            aq.noalias() = kq * w[0];
            av.noalias() = kv * w[0];
          } else {
            aq.noalias() += kq * w[i];
            av.noalias() += kv * w[i];
          }
        }
        qb += aq;
        vb += av;
      }
    }
  }
}

}  // extern "C"
