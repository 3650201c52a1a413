// The controller's per-substep torque law, compiled: Pinocchio's own RNEA (header-only, the same
// C++ templates the `pin` Python module runs) plus the friction model, and the substep loop around
// MuJoCo's mj_step2/mj_step1. modbot/control/native/__init__.py builds this file against the
// installed Pinocchio headers and loads it with ctypes; torque.py falls back to Python without it.
//
// The interface is plain C (no Python or MuJoCo headers, no C++ object crosses the library
// boundary): the Pinocchio model is rebuilt here from numbers (joint types, axes, placements,
// inertias, armature, gravity), MuJoCo is reached through function pointers and raw arrays.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

// What crosses the library boundary: named C structures, mirrored field by field in law.py
// (ctypes.Structure); modbot_struct_layouts() reports their sizes and offsets, and law.py refuses
// a library whose layouts differ from its own, so a drifted field cannot bind silently.
extern "C" {
struct ModbotModelSpec {  // the Pinocchio model, rebuilt here from numbers
  int32_t njoints;
  const int32_t *parents, *types;  // per joint after the universe
  const double *axes;              // 3 per joint (the unaligned joints' axis)
  const double *placements;        // 12 per joint: rotation row-major, translation
  const double *inertias;          // 13 per joint: mass, lever, inertia at the CoM row-major
  const double *armature;          // nv
  const double *gravity;           // 3 [m/s²]
};
struct ModbotConfig {  // the law, index maps and the Python controller's gain arrays
  int32_t law;  // 0: computed_torque, 1: paper_code
  int32_t n_arm;
  const int64_t *qpos_adr, *qvel_adr;  // MuJoCo address of each Pinocchio dof (nv)
  const int64_t *arm_dof, *arm_ctrl;   // Pinocchio dof, MuJoCo ctrl of each arm joint (n_arm)
  const double *kv, *viscous, *coulomb;  // shared with Python (faults edit them in place)
  double coulomb_velocity;               // [rad/s]
};
struct ModbotMujoco {  // MuJoCo's model, data, state arrays and the two halves of mj_step
  const void *model;
  void *data;
  const double *qpos, *qvel;
  double *ctrl;
  void *step1, *step2;
};
struct ModbotStepArrays {  // what modbot_controller_step reads and writes, owned by the env
  int32_t substeps;
  const double *ramp;                 // substeps fractions
  double *prev_ref, *last_ref;        // [rad/s], n_arm each
  double *kv_refs;                    // substeps × n_arm
  double *tau;                        // the last substep's torques [N·m]
  const int *bad_qpos, *bad_qvel, *bad_qacc;  // MuJoCo's bad-state warning counters
};
struct ModbotObserver {  // the momentum observer (modbot/control/observer.py), owned by Python
  double gain;            // K_O [1/s]
  double dt;              // physics substep [s]
  const double *effort;   // the drive's effort limits [N·m], n_arm
  double *residual;       // r [N·m], n_arm, updated in place
  double *acceleration;   // the last substep's measured q̈ = Δq̇/Δt [rad/s²], nv (Pinocchio order)
  // through r's own filter [N·m], 2 × n_arm: the clipped commanded torque, then the law's own
  double *filtered_torque;
};
}

// "Name=size:field@offset,field@offset,…;", as law.py's layouts() writes it.
#define FIELD(S, f) +std::string(#f "@") + std::to_string(offsetof(S, f)) + ","
#define LAYOUT(S, fields) (std::string(#S "=") + std::to_string(sizeof(S)) + ":" fields + ";")

namespace {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using StepFn = void (*)(const void *, void *);

// Joint type codes, shared with __init__.py.
enum JointType { RX = 0, RY = 1, RZ = 2, R_AXIS = 3, PX = 4, PY = 5, PZ = 6, P_AXIS = 7 };
// Pinocchio's names of those joint models, in the enum's order: Python reads them
// (modbot_joint_types) to code a model's joints, so the table exists only here.
const char *const JOINT_TYPE_NAMES =
    "JointModelRX,JointModelRY,JointModelRZ,JointModelRevoluteUnaligned,JointModelPX,"
    "JointModelPY,JointModelPZ,JointModelPrismaticUnaligned";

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
  // A whole control step (modbot_controller_step): the reference ramp over the substeps and the
  // Python-visible arrays it updates, and MuJoCo's bad-state warning counters.
  int substeps = 0;
  const double *ramp = nullptr;
  double *prev_ref = nullptr, *last_ref = nullptr, *kv_refs = nullptr, *tau = nullptr;
  // The motor map (modbot.control.motors): applied τ_j = clamp(scale_j·τ_j, ±limit_j), the
  // hook through which motor faults act on both backends; nominal: scale 1, limit +inf.
  const double *motor_scale = nullptr, *motor_limit = nullptr;
  const int *warning_count[3] = {nullptr, nullptr, nullptr};
  // The momentum observer: residual r ← r + K_O [B(q)(q̇⁺ − q̇) − Δt (τ_cmd − n − τ_f + r)] at
  // every substep (observer.py has the derivation); off while residual is null.
  double obs_gain = 0.0, obs_dt = 0.0;
  const double *obs_effort = nullptr;
  double *obs_acceleration = nullptr;  // Python-owned, nv
  double *obs_filtered_torque = nullptr;  // Python-owned, 2 × n_arm
  double *residual = nullptr;
  std::vector<double> obs_dv;  // Δq̇ over the substep (less Δt·a for computed_torque), nv
  Eigen::VectorXd obs_u;       // the torque part of the update (n_arm), see observer_before
  // B(q)·w without the mass matrix (mass_times): each joint's motion subspace (constant for the
  // 1-DoF joints make_joint builds) and the spatial accelerations and forces of its passes.
  std::vector<pinocchio::Motion> obs_axis;
  std::vector<int> obs_idx_v;  // each joint's velocity index
  std::vector<pinocchio::Motion> obs_acc;
  std::vector<pinocchio::Force> obs_force;
  Eigen::VectorXd obs_bw;  // B(q)·w, nv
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

// The observer's half before MuJoCo steps: what the update needs of the torques, from what
// substep_torque left in c->v, c->a and tau (observer.py's before_substep, rearranged: for
// computed_torque B·(Δq̇ − Δt·a) − Δt·(τ_cmd − τ_law), for paper_code B·Δq̇ − Δt·u).
inline void observer_before(Controller *c, const double *kv_ref, const double *tau) {
  for (int j = 0; j < c->n_arm; ++j) {
    const double limit = c->obs_effort[j];
    const double commanded = tau[j] > limit ? limit : (tau[j] < -limit ? -limit : tau[j]);
    // τ̄ ← τ̄ + K_O Δt (τ_cmd − τ̄): the first-order filter r applies to the fault torque, so a
    // weak motor's r is (k − 1)·τ̄ at every substep, not (k − 1)·τ_cmd one time constant late.
    double &filtered = c->obs_filtered_torque[j];
    filtered += c->obs_gain * c->obs_dt * (commanded - filtered);
    // and the law's unclipped torque, which the motor map scales where the law passes the limit
    double &law = c->obs_filtered_torque[c->n_arm + j];
    law += c->obs_gain * c->obs_dt * (tau[j] - law);
    if (c->law == 0) {  // n + τ_f = τ_law − B·a: the B·a part goes into the product after
      c->obs_u[j] = commanded - tau[j];
    } else {  // n = τ_law − kv⊙(q̇_ref − q̇); the friction model as the Python controller's
      const int64_t k = c->arm_dof[j];
      const double qd = c->v[k];
      double friction = c->viscous[j] * qd;
      if (c->coulomb[j] != 0.0) friction += c->coulomb[j] * std::tanh(qd / c->coulomb_velocity);
      c->obs_u[j] = commanded - tau[j] + (kv_ref[j] - c->kv[j] * qd) - friction;
    }
  }
}

// B(q)·w for the q of the law's last RNEA, into c->obs_bw: the velocity- and gravity-free part
// of RNEA (w as accelerations), on the joint placements data.liMi that RNEA left. Python forms B
// by CRBA and multiplies (observer.py); in this step CRBA put the observer at 1.059-1.069 of an
// env step, this at 1.026-1.045 (docs/diagnosis.md §1). The same product to rounding
// (tests/test_diagnosis.py holds the two backends' residuals equal).
inline void mass_times(Controller *c, const double *w) {
  const auto &model = c->model;
  const auto &liMi = c->data.liMi;
  for (int i = 1; i < model.njoints; ++i) {
    const int parent = model.parents[i];
    pinocchio::Motion &a = c->obs_acc[i];
    a = c->obs_axis[i] * w[c->obs_idx_v[i]];
    if (parent > 0) a += liMi[i].actInv(c->obs_acc[parent]);
    c->obs_force[i] = model.inertias[i] * a;
  }
  for (int i = model.njoints - 1; i > 0; --i) {
    const int k = c->obs_idx_v[i];
    c->obs_bw[k] = c->obs_axis[i].toVector().dot(c->obs_force[i].toVector())
                   + model.armature[k] * w[k];
    const int parent = model.parents[i];
    if (parent > 0) c->obs_force[parent] += liMi[i].act(c->obs_force[i]);
  }
}

// The observer's half after MuJoCo stepped: integrate r over the substep. c->v still holds q̇
// before the substep (substep_torque refills it at the next one).
inline void observer_after(Controller *c) {
  const int nv = c->model.nv;
  double *w = c->obs_dv.data();
  const double dt = c->obs_dt;
  for (int m = 0; m < nv; ++m) {
    w[m] = c->qvel[c->qvel_adr[m]] - c->v[m];
    c->obs_acceleration[m] = w[m] / dt;  // what the encoders' difference gives
    if (c->law == 0) w[m] -= dt * c->a[m];
  }
  mass_times(c, w);
  for (int j = 0; j < c->n_arm; ++j) {
    double &r = c->residual[j];
    r += c->obs_gain * (c->obs_bw[c->arm_dof[j]] - dt * (c->obs_u[j] + r));
  }
}

// For each row of kv_refs (substeps × n_arm): torque → ctrl → mj_step2 → mj_step1 (dm_control's
// order, as in ManipulatorEnv._simulate). The last torques go to tau.
void run_substeps(Controller *c, const double *kv_refs, int substeps, double *tau) {
  const int n = c->n_arm;
  for (int s = 0; s < substeps; ++s) {
    substep_torque(c, kv_refs + s * n, tau);  // tau: the controller's (commanded) torques
    if (c->residual != nullptr) observer_before(c, kv_refs + s * n, tau);
    if (c->motor_scale != nullptr) {
      for (int j = 0; j < n; ++j) {
        const double t = tau[j] * c->motor_scale[j], limit = c->motor_limit[j];
        c->ctrl[c->arm_ctrl[j]] = t > limit ? limit : (t < -limit ? -limit : t);
      }
    } else {
      for (int j = 0; j < n; ++j) c->ctrl[c->arm_ctrl[j]] = tau[j];
    }
    c->step2(c->mj_model, c->mj_data);
    c->step1(c->mj_model, c->mj_data);
    if (c->residual != nullptr) observer_after(c);
  }
}

}  // namespace

#define MODBOT_API __attribute__((visibility("default")))

extern "C" {

MODBOT_API const char *modbot_joint_types() { return JOINT_TYPE_NAMES; }

MODBOT_API const char *modbot_struct_layouts() {
  static const std::string layouts =
      LAYOUT(ModbotModelSpec, FIELD(ModbotModelSpec, njoints) FIELD(ModbotModelSpec, parents)
             FIELD(ModbotModelSpec, types) FIELD(ModbotModelSpec, axes)
             FIELD(ModbotModelSpec, placements) FIELD(ModbotModelSpec, inertias)
             FIELD(ModbotModelSpec, armature) FIELD(ModbotModelSpec, gravity)) +
      LAYOUT(ModbotConfig, FIELD(ModbotConfig, law) FIELD(ModbotConfig, n_arm)
             FIELD(ModbotConfig, qpos_adr) FIELD(ModbotConfig, qvel_adr)
             FIELD(ModbotConfig, arm_dof) FIELD(ModbotConfig, arm_ctrl) FIELD(ModbotConfig, kv)
             FIELD(ModbotConfig, viscous) FIELD(ModbotConfig, coulomb)
             FIELD(ModbotConfig, coulomb_velocity)) +
      LAYOUT(ModbotMujoco, FIELD(ModbotMujoco, model) FIELD(ModbotMujoco, data)
             FIELD(ModbotMujoco, qpos) FIELD(ModbotMujoco, qvel) FIELD(ModbotMujoco, ctrl)
             FIELD(ModbotMujoco, step1) FIELD(ModbotMujoco, step2)) +
      LAYOUT(ModbotStepArrays, FIELD(ModbotStepArrays, substeps) FIELD(ModbotStepArrays, ramp)
             FIELD(ModbotStepArrays, prev_ref) FIELD(ModbotStepArrays, last_ref)
             FIELD(ModbotStepArrays, kv_refs) FIELD(ModbotStepArrays, tau)
             FIELD(ModbotStepArrays, bad_qpos) FIELD(ModbotStepArrays, bad_qvel)
             FIELD(ModbotStepArrays, bad_qacc)) +
      LAYOUT(ModbotObserver, FIELD(ModbotObserver, gain) FIELD(ModbotObserver, dt)
             FIELD(ModbotObserver, effort) FIELD(ModbotObserver, residual)
             FIELD(ModbotObserver, acceleration) FIELD(ModbotObserver, filtered_torque));
  return layouts.c_str();
}

MODBOT_API void *modbot_controller_new(const ModbotModelSpec *spec) {
  auto *c = new Controller();
  const pinocchio::SE3 identity = pinocchio::SE3::Identity();
  for (int i = 1; i <= spec->njoints; ++i) {
    c->model.addJoint(spec->parents[i - 1],
                      make_joint(spec->types[i - 1], spec->axes + 3 * (i - 1)), identity,
                      "joint" + std::to_string(i));
  }
  set_bodies(c, spec->placements, spec->inertias);
  const int nv = c->model.nv;
  for (int k = 0; k < nv; ++k) c->model.armature[k] = spec->armature[k];
  const double *g = spec->gravity;
  c->model.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
  c->data = Data(c->model);
  c->q = Eigen::VectorXd::Zero(c->model.nq);
  c->v = c->a = c->zero = Eigen::VectorXd::Zero(nv);
  return c;
}

MODBOT_API void modbot_controller_free(void *ctx) { delete static_cast<Controller *>(ctx); }

// Re-read placements and inertias (a swapped module the controller knows about).
MODBOT_API void modbot_controller_set_bodies(void *ctx, const double *placements,
                                             const double *inertias) {
  set_bodies(static_cast<Controller *>(ctx), placements, inertias);
}

MODBOT_API void modbot_controller_configure(void *ctx, const ModbotConfig *cfg) {
  auto *c = static_cast<Controller *>(ctx);
  const int nv = c->model.nv;
  c->law = cfg->law;
  c->n_arm = cfg->n_arm;
  c->qpos_adr.assign(cfg->qpos_adr, cfg->qpos_adr + nv);
  c->qvel_adr.assign(cfg->qvel_adr, cfg->qvel_adr + nv);
  c->arm_dof.assign(cfg->arm_dof, cfg->arm_dof + cfg->n_arm);
  c->arm_ctrl.assign(cfg->arm_ctrl, cfg->arm_ctrl + cfg->n_arm);
  c->kv = cfg->kv;
  c->viscous = cfg->viscous;
  c->coulomb = cfg->coulomb;
  c->coulomb_velocity = cfg->coulomb_velocity;
}

MODBOT_API void modbot_controller_bind(void *ctx, const ModbotMujoco *mj) {
  auto *c = static_cast<Controller *>(ctx);
  c->mj_model = mj->model;
  c->mj_data = mj->data;
  c->qpos = mj->qpos;
  c->qvel = mj->qvel;
  c->ctrl = mj->ctrl;
  c->step1 = reinterpret_cast<StepFn>(mj->step1);
  c->step2 = reinterpret_cast<StepFn>(mj->step2);
}

// One substep's torque for the bound state.
MODBOT_API void modbot_controller_torque(void *ctx, const double *kv_ref, double *tau) {
  substep_torque(static_cast<Controller *>(ctx), kv_ref, tau);
}


MODBOT_API void modbot_controller_bind_step(void *ctx, const ModbotStepArrays *arrays) {
  auto *c = static_cast<Controller *>(ctx);
  c->substeps = arrays->substeps;
  c->ramp = arrays->ramp;
  c->prev_ref = arrays->prev_ref;
  c->last_ref = arrays->last_ref;
  c->kv_refs = arrays->kv_refs;
  c->tau = arrays->tau;
  c->warning_count[0] = arrays->bad_qpos;
  c->warning_count[1] = arrays->bad_qvel;
  c->warning_count[2] = arrays->bad_qacc;
}

// The motor map (modbot.control.motors) every substep applies to the arm torques.
MODBOT_API void modbot_controller_bind_motors(void *ctx, const double *scale,
                                              const double *limit) {
  auto *c = static_cast<Controller *>(ctx);
  c->motor_scale = scale;
  c->motor_limit = limit;
}

// The momentum observer's gain, substep and the Python-owned effort and residual arrays.
MODBOT_API void modbot_controller_bind_observer(void *ctx, const ModbotObserver *obs) {
  auto *c = static_cast<Controller *>(ctx);
  c->obs_gain = obs->gain;
  c->obs_dt = obs->dt;
  c->obs_effort = obs->effort;
  c->residual = obs->residual;
  c->obs_acceleration = obs->acceleration;
  c->obs_filtered_torque = obs->filtered_torque;
  c->obs_dv.assign(c->model.nv, 0.0);
  c->obs_u = Eigen::VectorXd::Zero(c->n_arm);
  c->obs_bw = Eigen::VectorXd::Zero(c->model.nv);
  // Each joint's motion subspace S (6 × 1), read once from a kinematics pass: constant for
  // every joint make_joint builds (revolute and prismatic, aligned or not).
  const int nj = c->model.njoints;
  c->obs_axis.assign(nj, pinocchio::Motion::Zero());
  c->obs_idx_v.assign(nj, 0);
  c->obs_acc.assign(nj, pinocchio::Motion::Zero());
  c->obs_force.assign(nj, pinocchio::Force::Zero());
  pinocchio::rnea(c->model, c->data, pinocchio::neutral(c->model), c->zero, c->zero);
  for (int i = 1; i < nj; ++i) {
    const Eigen::Matrix<double, 6, 1> axis = c->data.joints[i].S().matrix().col(0);
    c->obs_axis[i] = pinocchio::Motion(axis);
    c->obs_idx_v[i] = c->model.joints[i].idx_v();
  }
}

// ManipulatorEnv._simulate for a new arm command cmd [rad/s], compiled: ramp the reference from
// prev_ref to cmd over the substeps, run them, prev_ref = cmd. Returns how many bad-state warnings
// MuJoCo raised meanwhile (it resets a diverged state itself), so 0 means a sound step.
MODBOT_API int modbot_controller_step(void *ctx, const double *cmd) {
  auto *c = static_cast<Controller *>(ctx);
  const int n = c->n_arm;
  int before = 0;
  for (const int *w : c->warning_count) before += *w;
  for (int s = 0; s < c->substeps; ++s) {
    for (int j = 0; j < n; ++j) {
      const double ref = c->prev_ref[j] + c->ramp[s] * (cmd[j] - c->prev_ref[j]);
      c->kv_refs[s * n + j] = ref * c->kv[j];
      if (s == c->substeps - 1) c->last_ref[j] = ref;
    }
  }
  for (int j = 0; j < n; ++j) c->prev_ref[j] = cmd[j];
  run_substeps(c, c->kv_refs, c->substeps, c->tau);
  int after = 0;
  for (const int *w : c->warning_count) after += *w;
  return after - before;
}

}  // extern "C"
