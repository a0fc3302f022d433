// Pinocchio's side of the kernel comparison in docs/perf.md: the same operations as
// `cargo bench -p rac-benches --bench kinematics --bench dynamics`, on the same URDFs, timed on
// the machine at hand. Built and run by benches/pinocchio/run.sh (Pinocchio from PyPI, compiled
// here with -O3 -march=native: the templates are instantiated in this file, not taken from the
// wheel's precompiled library).
//
// Usage: bench MODEL TIP_FRAME [NAME], MODEL a Pinocchio model saved as text (`saveToText`):
// run.sh parses the URDF with Pinocchio's own parser in Python and saves it, because a model
// built by the wheel's precompiled parser (plain x86-64, most likely 16-byte Eigen alignment)
// crashed this -march=native build (32-byte alignment) at the first call.
// Prints one line per operation: `NAME/op median_ns min_ns`, each the per-call time of a batch
// of calls, median and minimum over the batches.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/serialization.hpp"

namespace pin = pinocchio;

// Keeps the compiler from discarding or hoisting a call whose result is only in `p`.
template<typename T>
inline void keep(T & p)
{
  asm volatile("" : : "g"(&p) : "memory");
}

struct Timing
{
  double median_ns;
  double min_ns;
};

// Warm-up of about 0.3 s, then `batches` batches of calls sized to about 2 ms each.
Timing time_it(const std::function<void()> & f, int batches = 201)
{
  using clock = std::chrono::steady_clock;
  auto start = clock::now();
  long calls = 0;
  while (std::chrono::duration<double>(clock::now() - start).count() < 0.3)
  {
    f();
    ++calls;
  }
  const double per_call = 0.3 / std::max(calls, 1L);
  const long n = std::max(1L, static_cast<long>(2e-3 / per_call));
  std::vector<double> t(batches);
  for (auto & ti : t)
  {
    auto t0 = clock::now();
    for (long i = 0; i < n; ++i)
      f();
    ti = std::chrono::duration<double, std::nano>(clock::now() - t0).count() / n;
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t.front()};
}

int main(int argc, char ** argv)
{
  if (argc < 3)
  {
    std::fprintf(stderr, "usage: %s MODEL TIP_FRAME [NAME]\n", argv[0]);
    return 2;
  }
  const std::string name = argc > 3 ? argv[3] : "robot";
  pin::Model model;
  model.loadFromText(argv[1]);
  pin::Data data(model);
  if (!model.existFrame(argv[2]))
  {
    std::fprintf(stderr, "no frame %s in %s\n", argv[2], argv[1]);
    return 2;
  }
  const auto tip = model.getFrameId(argv[2]);
  const int nv = model.nv;

  // A state within the joint limits (clamped to ±3 as rac's benches do), seeded.
  std::mt19937_64 rng(7);
  Eigen::VectorXd q(model.nq), v(nv), a(nv);
  for (int i = 0; i < model.nq; ++i)
  {
    const double lo = std::max(model.lowerPositionLimit[i], -3.0);
    const double hi = std::min(model.upperPositionLimit[i], 3.0);
    q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  for (int i = 0; i < nv; ++i)
  {
    v[i] = std::uniform_real_distribution<double>(-2.0, 2.0)(rng);
    a[i] = std::uniform_real_distribution<double>(-2.0, 2.0)(rng);
  }
  const Eigen::VectorXd tau = pin::rnea(model, data, q, v, a);
  pin::Data::Matrix6x J(6, nv), dJ(6, nv);
  J.setZero();
  dJ.setZero();

  auto report = [&](const char * op, const std::function<void()> & f) {
    const Timing t = time_it(f);
    std::printf("%s/%s %.1f %.1f\n", name.c_str(), op, t.median_ns, t.min_ns);
    std::fflush(stdout);
  };

  report("forward_kinematics", [&] {
    pin::forwardKinematics(model, data, q);
    pin::updateFramePlacements(model, data);
    keep(data);
  });
  report("fk_and_jacobian", [&] {
    pin::computeFrameJacobian(model, data, q, tip, pin::LOCAL_WORLD_ALIGNED, J);
    keep(J);
  });
  report("rnea", [&] {
    pin::rnea(model, data, q, v, a);
    keep(data);
  });
  report("crba", [&] {
    pin::crba(model, data, q);
    keep(data);
  });
  // rac's CRBA works in world axes; Pinocchio offers that convention too, and the comparison
  // is against the faster of its two (LOCAL, the default, on ur5 and panda: docs/perf.md).
  report("crba_world", [&] {
    pin::crba(model, data, q, pin::Convention::WORLD);
    keep(data);
  });
  report("coriolis", [&] {
    pin::computeCoriolisMatrix(model, data, q, v);
    keep(data);
  });
  report("gravity", [&] {
    pin::computeGeneralizedGravity(model, data, q);
    keep(data);
  });
  report("aba", [&] {
    pin::aba(model, data, q, v, tau);
    keep(data);
  });
  report("minv", [&] {
    pin::computeMinverse(model, data, q);
    keep(data);
  });

  // The task-space bundle as a Pinocchio user would assemble what rac's `task_space` returns:
  // the tip's placement, J and J̇ (one pass), M, C and g, then for a square J
  // Λ = J⁻ᵀ M J⁻¹, μ = J⁻ᵀ (C − M J⁻¹ J̇) J⁻¹, p = J⁻ᵀ g, and for a redundant one, with the
  // M⁻¹-weighted pseudo-inverse J̄ = M⁻¹ Jᵀ Λ and Λ = (J M⁻¹ Jᵀ)⁻¹,
  // μ = J̄ᵀ C J̄ − Λ J̇ J̄, p = J̄ᵀ g.
  Eigen::MatrixXd lambda(6, 6), mu(6, 6);
  Eigen::VectorXd p(6);
  report("task_space_bundle", [&] {
    pin::computeJointJacobiansTimeVariation(model, data, q, v);
    pin::updateFramePlacement(model, data, tip);
    pin::getFrameJacobian(model, data, tip, pin::LOCAL_WORLD_ALIGNED, J);
    pin::getFrameJacobianTimeVariation(model, data, tip, pin::LOCAL_WORLD_ALIGNED, dJ);
    pin::crba(model, data, q);
    data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
    pin::computeCoriolisMatrix(model, data, q, v);
    pin::computeGeneralizedGravity(model, data, q);
    if (nv == 6)
    {
      const Eigen::Matrix<double, 6, 6> ji = J.leftCols<6>().partialPivLu().inverse();
      lambda.noalias() = ji.transpose() * data.M * ji;
      mu.noalias() = ji.transpose() * (data.C - data.M * ji * dJ) * ji;
      p.noalias() = ji.transpose() * data.g;
    }
    else
    {
      const Eigen::LLT<Eigen::MatrixXd> llt(data.M);
      const Eigen::MatrixXd minv_jt = llt.solve(J.transpose());
      lambda = (J * minv_jt).inverse();
      const Eigen::MatrixXd jbar = minv_jt * lambda;
      mu.noalias() = jbar.transpose() * data.C * jbar - lambda * dJ * jbar;
      p.noalias() = jbar.transpose() * data.g;
    }
    keep(lambda);
    keep(mu);
    keep(p);
  });
  return 0;
}
