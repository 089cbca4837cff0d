// The Pinocchio side of the peer benchmark (benches/peer/README.md "flebot vs Pinocchio: time"):
// the `libpinocchio` 4.1.0 wheel's headers, compiled into this file at -O3 -march=native (no
// explicit template instantiation: every algorithm is instantiated here, with these flags; no
// library of the wheel is linked: its generic x86-64 build's Eigen layout differs from
// -march=native's, and a Model made by its URDF parser does not survive the crossing),
// timing crba, nonLinearEffects, computeGeneralizedGravity, aba, the tip frame's Jacobian
// (computeFrameJacobian, LOCAL_WORLD_ALIGNED) and forward kinematics of the tip frame
// (forwardKinematics + updateFramePlacement) on the states of a file, the minimum over ROUNDS
// rounds of the mean time per call over the states. Built and run by peer_bench.py.
//
//   pinocchio_bench MODEL STATES ROUNDS
//
// MODEL: Pinocchio's own model of the URDF (`pinocchio.buildModelFromUrdf`, the locked joints
// removed by `buildReducedModel`), written as numbers by peer_bench.py (`model_text`) and
// rebuilt here joint by joint with the same joint types, placements and inertias: a first
// line "njoints", then per joint "TYPE parent R(9, rows) p(3) mass lever(3) I(9) [axis(3)]"
// with TYPE one of RX RY RZ RU (revolute unaligned), then "TIP parent R(9) p(3)".
// STATES: a first line "n nq", then n lines of q (nq), v (nq) and tau (nq). Prints one JSON
// object: the nanoseconds per call of each function, and the values at the first state (M, h =
// nonLinearEffects - gravity, g, qdd, J's position rows, p) for the driver to check that both
// sides computed the same arm.

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/model.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"

using Clock = std::chrono::steady_clock;

static volatile double sink = 0.0;

template <typename F>
static double time_ns(int rounds, size_t n, F f) {
  double best = std::numeric_limits<double>::infinity();
  for (int r = 0; r < rounds; ++r) {
    auto t0 = Clock::now();
    for (size_t i = 0; i < n; ++i) f(i);
    auto t1 = Clock::now();
    double ns = std::chrono::duration<double, std::nano>(t1 - t0).count() / double(n);
    if (ns < best) best = ns;
  }
  return best;
}

static void print_matrix(const char* key, const Eigen::MatrixXd& m) {
  std::printf("\"%s\": [", key);
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    std::printf("%s[", i ? ", " : "");
    for (Eigen::Index j = 0; j < m.cols(); ++j) std::printf("%s%.17g", j ? ", " : "", m(i, j));
    std::printf("]");
  }
  std::printf("]");
}

static Eigen::Matrix3d read3x3(std::istream& in) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) in >> m(i, j);
  return m;
}

static Eigen::Vector3d read3(std::istream& in) {
  Eigen::Vector3d v;
  in >> v[0] >> v[1] >> v[2];
  return v;
}

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MODEL STATES ROUNDS\n", argv[0]);
    return 2;
  }
  const int rounds = std::stoi(argv[3]);
  pinocchio::Model model;
  std::ifstream min(argv[1]);
  int njoints = 0;
  min >> njoints;
  for (int k = 1; k <= njoints; ++k) {
    std::string type;
    int parent = 0;
    min >> type >> parent;
    Eigen::Matrix3d R = read3x3(min);
    Eigen::Vector3d p = read3(min);
    double mass = 0.0;
    min >> mass;
    Eigen::Vector3d lever = read3(min);
    Eigen::Matrix3d I = read3x3(min);
    const pinocchio::SE3 placement(R, p);
    const std::string name = "j" + std::to_string(k);
    pinocchio::JointIndex id;
    if (type == "RX") {
      id = model.addJoint(parent, pinocchio::JointModelRX(), placement, name);
    } else if (type == "RY") {
      id = model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
    } else if (type == "RZ") {
      id = model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
    } else if (type == "RU") {
      id = model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(read3(min)), placement, name);
    } else {
      std::fprintf(stderr, "joint %d: type %s not handled\n", k, type.c_str());
      return 2;
    }
    model.appendBodyToJoint(id, pinocchio::Inertia(mass, lever, I));
  }
  std::string tag;
  int tip_parent = 0;
  min >> tag >> tip_parent;
  const Eigen::Matrix3d R_tip = read3x3(min);
  const Eigen::Vector3d p_tip = read3(min);
  if (!min || tag != "TIP") {
    std::fprintf(stderr, "model: the file is malformed\n");
    return 2;
  }
  const auto tip = model.addFrame(
      pinocchio::Frame("tip", tip_parent, pinocchio::SE3(R_tip, p_tip), pinocchio::OP_FRAME), false);
  pinocchio::Data data(model);

  std::ifstream in(argv[2]);
  size_t n = 0;
  int nq = 0;
  in >> n >> nq;
  if (!in || nq != model.nq) {
    std::fprintf(stderr, "states: %d coordinates, the model has %d\n", nq, int(model.nq));
    return 2;
  }
  std::vector<Eigen::VectorXd> q(n, Eigen::VectorXd(nq)), v(n, Eigen::VectorXd(nq)),
      tau(n, Eigen::VectorXd(nq));
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < nq; ++k) in >> q[i][k];
    for (int k = 0; k < nq; ++k) in >> v[i][k];
    for (int k = 0; k < nq; ++k) in >> tau[i][k];
  }
  if (!in) {
    std::fprintf(stderr, "states: the file ends early\n");
    return 2;
  }
  pinocchio::Data::Matrix6x J(6, model.nv);
  J.setZero();

  const double t_crba = time_ns(rounds, n, [&](size_t i) {
    pinocchio::crba(model, data, q[i]);
    sink = sink + data.M(0, 0);
  });
  const double t_nle = time_ns(rounds, n, [&](size_t i) {
    pinocchio::nonLinearEffects(model, data, q[i], v[i]);
    sink = sink + data.nle[0];
  });
  const double t_g = time_ns(rounds, n, [&](size_t i) {
    pinocchio::computeGeneralizedGravity(model, data, q[i]);
    sink = sink + data.g[0];
  });
  const double t_aba = time_ns(rounds, n, [&](size_t i) {
    pinocchio::aba(model, data, q[i], v[i], tau[i]);
    sink = sink + data.ddq[0];
  });
  const double t_jac = time_ns(rounds, n, [&](size_t i) {
    pinocchio::computeFrameJacobian(model, data, q[i], tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
    sink = sink + J(0, 0);
  });
  const double t_fk = time_ns(rounds, n, [&](size_t i) {
    pinocchio::forwardKinematics(model, data, q[i]);
    pinocchio::updateFramePlacement(model, data, tip);
    sink = sink + data.oMf[tip].translation()[0];
  });

  // The values at the first state.
  pinocchio::crba(model, data, q[0]);
  Eigen::MatrixXd M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  Eigen::VectorXd g = pinocchio::computeGeneralizedGravity(model, data, q[0]);
  Eigen::VectorXd h = pinocchio::nonLinearEffects(model, data, q[0], v[0]) - g;
  Eigen::VectorXd qdd = pinocchio::aba(model, data, q[0], v[0], tau[0]);
  J.setZero();
  pinocchio::computeFrameJacobian(model, data, q[0], tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
  pinocchio::forwardKinematics(model, data, q[0]);
  pinocchio::updateFramePlacement(model, data, tip);
  Eigen::MatrixXd p = data.oMf[tip].translation();

  std::printf("{\"ns\": {\"crba\": %.3f, \"nonLinearEffects\": %.3f, \"computeGeneralizedGravity\": %.3f, "
              "\"aba\": %.3f, \"computeFrameJacobian\": %.3f, \"forwardKinematics\": %.3f}, \"nq\": %d, "
              "\"states\": %zu, \"rounds\": %d, \"first\": {",
              t_crba, t_nle, t_g, t_aba, t_jac, t_fk, int(model.nq), n, rounds);
  print_matrix("M", M);
  std::printf(", ");
  print_matrix("h", h.transpose());
  std::printf(", ");
  print_matrix("g", g.transpose());
  std::printf(", ");
  print_matrix("qdd", qdd.transpose());
  std::printf(", ");
  print_matrix("J", J.topRows(3));
  std::printf(", ");
  print_matrix("p", p.transpose());
  std::printf("}, \"sink\": %.3g}\n", double(sink));
  return 0;
}
