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
using ObjectVelocityFn = void (*)(const void *, const void *, int, int, double *, int);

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
  // The robot part of the observation (modbot_observe), written into the env's buffer.
  ObjectVelocityFn object_velocity = nullptr;
  int tip_body = 0, xbody_type = 0, n_fingers = 0;
  std::vector<int64_t> arm_qpos_adr, arm_qvel_adr, finger_qpos_adr;
  const double *hand_pos = nullptr, *hand_quat = nullptr;  // d->xpos, d->xquat of the tip body
  double *twist = nullptr, *obs = nullptr;
  int64_t at_sin = 0, at_cos = 0, at_vel = 0, at_finger = -1, at_hand_pos = 0, at_hand_quat = 0,
          at_linvel = 0, at_angvel = 0;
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

// For each row of kv_refs (substeps × n_arm): torque → ctrl → mj_step2 → mj_step1 (dm_control's
// order, as in ManipulatorEnv._simulate). The last torques go to tau.
void run_substeps(Controller *c, const double *kv_refs, int substeps, double *tau) {
  const int n = c->n_arm;
  for (int s = 0; s < substeps; ++s) {
    substep_torque(c, kv_refs + s * n, tau);  // tau: the controller's (commanded) torques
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
  }
}

}  // namespace

#define MODBOT_API __attribute__((visibility("default")))

extern "C" {

MODBOT_API const char *modbot_joint_types() { return JOINT_TYPE_NAMES; }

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


// Where modbot_controller_step reads and writes: ramp (substeps fractions), the previous and last
// references [rad/s] (n_arm each), kv_refs (substeps × n_arm), the last torques, and the counters
// of MuJoCo's three bad-state warnings (qpos, qvel, qacc).
MODBOT_API void modbot_controller_bind_step(void *ctx, int substeps, const double *ramp,
                                            double *prev_ref, double *last_ref, double *kv_refs,
                                            double *tau, const int *bad_qpos,
                                            const int *bad_qvel, const int *bad_qacc) {
  auto *c = static_cast<Controller *>(ctx);
  c->substeps = substeps;
  c->ramp = ramp;
  c->prev_ref = prev_ref;
  c->last_ref = last_ref;
  c->kv_refs = kv_refs;
  c->tau = tau;
  c->warning_count[0] = bad_qpos;
  c->warning_count[1] = bad_qvel;
  c->warning_count[2] = bad_qacc;
}

// The observation layout (offsets into obs; at_finger < 0: no gripper) and its sources.
MODBOT_API void modbot_controller_bind_motors(void *ctx, const double *scale,
                                              const double *limit) {
  auto *c = static_cast<Controller *>(ctx);
  c->motor_scale = scale;
  c->motor_limit = limit;
}

MODBOT_API void modbot_observer_bind(void *ctx, void *object_velocity, int xbody_type,
                                     int tip_body, int n_fingers, const int64_t *arm_qpos_adr,
                                     const int64_t *arm_qvel_adr, const int64_t *finger_qpos_adr,
                                     const double *hand_pos, const double *hand_quat,
                                     double *twist, double *obs, const int64_t *offsets) {
  auto *c = static_cast<Controller *>(ctx);
  const int n = c->n_arm;
  c->object_velocity = reinterpret_cast<ObjectVelocityFn>(object_velocity);
  c->xbody_type = xbody_type;
  c->tip_body = tip_body;
  c->n_fingers = n_fingers;
  c->arm_qpos_adr.assign(arm_qpos_adr, arm_qpos_adr + n);
  c->arm_qvel_adr.assign(arm_qvel_adr, arm_qvel_adr + n);
  c->finger_qpos_adr.assign(finger_qpos_adr, finger_qpos_adr + n_fingers);
  c->hand_pos = hand_pos;
  c->hand_quat = hand_quat;
  c->twist = twist;
  c->obs = obs;
  c->at_sin = offsets[0];
  c->at_cos = offsets[1];
  c->at_vel = offsets[2];
  c->at_finger = offsets[3];
  c->at_hand_pos = offsets[4];
  c->at_hand_quat = offsets[5];
  c->at_linvel = offsets[6];
  c->at_angvel = offsets[7];
}

// ManipulatorEnv._observe's robot part: joint sin, cos, velocity, finger positions, hand
// position, quaternion (x, y, z, w) and twist at the body frame origin, world-aligned.
MODBOT_API void modbot_observe(void *ctx) {
  auto *c = static_cast<Controller *>(ctx);
  double *o = c->obs;
  for (int j = 0; j < c->n_arm; ++j) {
    const double q = c->qpos[c->arm_qpos_adr[j]];
    o[c->at_sin + j] = std::sin(q);
    o[c->at_cos + j] = std::cos(q);
    o[c->at_vel + j] = c->qvel[c->arm_qvel_adr[j]];
  }
  if (c->at_finger >= 0)
    for (int k = 0; k < c->n_fingers; ++k) o[c->at_finger + k] = c->qpos[c->finger_qpos_adr[k]];
  for (int k = 0; k < 3; ++k) o[c->at_hand_pos + k] = c->hand_pos[k];
  for (int k = 0; k < 3; ++k) o[c->at_hand_quat + k] = c->hand_quat[k + 1];
  o[c->at_hand_quat + 3] = c->hand_quat[0];
  // (angular, linear), as mj_objectVelocity gives them.
  c->object_velocity(c->mj_model, c->mj_data, c->xbody_type, c->tip_body, c->twist, 0);
  for (int k = 0; k < 3; ++k) {
    o[c->at_linvel + k] = c->twist[3 + k];
    o[c->at_angvel + k] = c->twist[k];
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
