// The controller's per-substep torque law, compiled: Pinocchio's own RNEA (header-only, the same
// C++ templates the `pin` Python module runs) plus the friction model, and the substep loop around
// MuJoCo's mj_step2/mj_step1. modbot/control/native/__init__.py builds this file against the
// installed Pinocchio headers and loads it with ctypes; torque.py falls back to Python without it.
//
// The interface is plain C (no Python or MuJoCo headers, no C++ object crosses the library
// boundary): the Pinocchio model is rebuilt here from numbers (joint types, axes, placements,
// inertias, armature, gravity), MuJoCo is reached through function pointers and raw arrays.

#include <cmath>
#include <cstdint>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using StepFn = void (*)(const void *, void *);

// Joint type codes, shared with __init__.py.
enum JointType { RX = 0, RY = 1, RZ = 2, R_AXIS = 3, PX = 4, PY = 5, PZ = 6, P_AXIS = 7 };

struct Controller {
  Model model;
  Data data;
  Eigen::VectorXd q, v, a, zero;
  int law = 0;  // 0: computed_torque, 1: paper_code
  int n_arm = 0;
  std::vector<int64_t> qpos_adr, qvel_adr;  // MuJoCo address of each Pinocchio dof
  std::vector<int64_t> arm_dof;             // Pinocchio dof of each arm joint
  std::vector<int64_t> arm_ctrl;            // MuJoCo ctrl index of each arm joint
  // Gains and friction live in NumPy arrays owned by the Python controller (faults edit them).
  const double *kv = nullptr, *viscous = nullptr, *coulomb = nullptr;
  double coulomb_velocity = 1.0;
  // MuJoCo: model, data, their state arrays, and the two halves of mj_step.
  const void *mj_model = nullptr;
  void *mj_data = nullptr;
  const double *qpos = nullptr, *qvel = nullptr;
  double *ctrl = nullptr;
  StepFn step1 = nullptr, step2 = nullptr;
};

pinocchio::JointModel make_joint(int type, const double *axis) {
  const Eigen::Vector3d ax(axis[0], axis[1], axis[2]);
  switch (type) {
    case RX: return pinocchio::JointModelRX();
    case RY: return pinocchio::JointModelRY();
    case RZ: return pinocchio::JointModelRZ();
    case R_AXIS: return pinocchio::JointModelRevoluteUnaligned(ax);
    case PX: return pinocchio::JointModelPX();
    case PY: return pinocchio::JointModelPY();
    case PZ: return pinocchio::JointModelPZ();
    default: return pinocchio::JointModelPrismaticUnaligned(ax);
  }
}

// placement: 12 numbers per joint (rotation row-major, translation); inertia: 13 numbers per joint
// (mass, lever, rotational inertia at the centre of mass row-major).
void set_bodies(Controller *c, const double *placements, const double *inertias) {
  for (int i = 1; i < c->model.njoints; ++i) {
    const double *p = placements + 12 * (i - 1), *in = inertias + 13 * (i - 1);
    Eigen::Matrix3d R, I;
    R << p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8];
    I << in[4], in[5], in[6], in[7], in[8], in[9], in[10], in[11], in[12];
    c->model.jointPlacements[i] = pinocchio::SE3(R, Eigen::Vector3d(p[9], p[10], p[11]));
    c->model.inertias[i] =
        pinocchio::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), I);
  }
}

// τ for the state in c->qpos/c->qvel and one row of kv⊙q̇_ref, written to tau (n_arm values).
inline void substep_torque(Controller *c, const double *kv_ref, double *tau) {
  const int nv = c->model.nv;
  for (int k = 0; k < nv; ++k) {
    c->q[k] = c->qpos[c->qpos_adr[k]];
    c->v[k] = c->qvel[c->qvel_adr[k]];
  }
  if (c->law == 0) {  // computed_torque: RNEA(q, q̇, kv⊙(q̇_ref − q̇)) + τ_f(q̇)
    for (int j = 0; j < c->n_arm; ++j) {
      const int64_t k = c->arm_dof[j];
      c->a[k] = kv_ref[j] - c->kv[j] * c->v[k];
    }
    pinocchio::rnea(c->model, c->data, c->q, c->v, c->a);
    for (int j = 0; j < c->n_arm; ++j) {
      const double qd = c->v[c->arm_dof[j]];
      double t = c->data.tau[c->arm_dof[j]] + c->viscous[j] * qd;
      if (c->coulomb[j] != 0.0) t += c->coulomb[j] * std::tanh(qd / c->coulomb_velocity);
      tau[j] = t;
    }
  } else {  // paper_code: RNEA(q, q̇, 0) + kv⊙(q̇_ref − q̇), kv in N·m·s/rad
    pinocchio::rnea(c->model, c->data, c->q, c->v, c->zero);
    for (int j = 0; j < c->n_arm; ++j) {
      const double qd = c->v[c->arm_dof[j]];
      tau[j] = c->data.tau[c->arm_dof[j]] + kv_ref[j] - c->kv[j] * qd;
    }
  }
}

}  // namespace

#define MODBOT_API __attribute__((visibility("default")))

extern "C" {

MODBOT_API int modbot_native_abi() { return 1; }

MODBOT_API void *modbot_controller_new(int njoints, const int *parents, const int *types,
                                       const double *axes, const double *placements,
                                       const double *inertias, const double *armature,
                                       const double *gravity) {
  auto *c = new Controller();
  const pinocchio::SE3 identity = pinocchio::SE3::Identity();
  for (int i = 1; i <= njoints; ++i) {
    c->model.addJoint(parents[i - 1], make_joint(types[i - 1], axes + 3 * (i - 1)), identity,
                      "joint" + std::to_string(i));
  }
  set_bodies(c, placements, inertias);
  const int nv = c->model.nv;
  for (int k = 0; k < nv; ++k) c->model.armature[k] = armature[k];
  c->model.gravity.linear(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]));
  c->data = Data(c->model);
  c->q = Eigen::VectorXd::Zero(c->model.nq);
  c->v = c->a = c->zero = Eigen::VectorXd::Zero(nv);
  return c;
}

MODBOT_API void modbot_controller_free(void *ctx) { delete static_cast<Controller *>(ctx); }

MODBOT_API int modbot_controller_nv(void *ctx) { return static_cast<Controller *>(ctx)->model.nv; }

// Re-read placements and inertias (a swapped module the controller knows about).
MODBOT_API void modbot_controller_set_bodies(void *ctx, const double *placements,
                                             const double *inertias) {
  set_bodies(static_cast<Controller *>(ctx), placements, inertias);
}

MODBOT_API void modbot_controller_configure(void *ctx, int law, int n_arm,
                                            const int64_t *qpos_adr, const int64_t *qvel_adr,
                                            const int64_t *arm_dof, const int64_t *arm_ctrl,
                                            const double *kv, const double *viscous,
                                            const double *coulomb, double coulomb_velocity) {
  auto *c = static_cast<Controller *>(ctx);
  const int nv = c->model.nv;
  c->law = law;
  c->n_arm = n_arm;
  c->qpos_adr.assign(qpos_adr, qpos_adr + nv);
  c->qvel_adr.assign(qvel_adr, qvel_adr + nv);
  c->arm_dof.assign(arm_dof, arm_dof + n_arm);
  c->arm_ctrl.assign(arm_ctrl, arm_ctrl + n_arm);
  c->kv = kv;
  c->viscous = viscous;
  c->coulomb = coulomb;
  c->coulomb_velocity = coulomb_velocity;
}

MODBOT_API void modbot_controller_bind(void *ctx, const void *mj_model, void *mj_data,
                                       const double *qpos, const double *qvel, double *ctrl,
                                       void *step1, void *step2) {
  auto *c = static_cast<Controller *>(ctx);
  c->mj_model = mj_model;
  c->mj_data = mj_data;
  c->qpos = qpos;
  c->qvel = qvel;
  c->ctrl = ctrl;
  c->step1 = reinterpret_cast<StepFn>(step1);
  c->step2 = reinterpret_cast<StepFn>(step2);
}

// One substep's torque for the bound state.
MODBOT_API void modbot_controller_torque(void *ctx, const double *kv_ref, double *tau) {
  substep_torque(static_cast<Controller *>(ctx), kv_ref, tau);
}

// A whole control step: for each row of kv_refs (substeps × n_arm), torque → ctrl → mj_step2 →
// mj_step1 (dm_control's order, as in ManipulatorEnv._simulate). The last torques go to tau.
MODBOT_API void modbot_controller_run(void *ctx, const double *kv_refs, int substeps,
                                      double *tau) {
  auto *c = static_cast<Controller *>(ctx);
  const int n = c->n_arm;
  for (int s = 0; s < substeps; ++s) {
    substep_torque(c, kv_refs + s * n, tau);
    for (int j = 0; j < n; ++j) c->ctrl[c->arm_ctrl[j]] = tau[j];
    c->step2(c->mj_model, c->mj_data);
    c->step1(c->mj_model, c->mj_data);
  }
}

}  // extern "C"
