// Every shipped model's forward kinematics against Orocos KDL, an independent implementation:
// ChainFkSolverPos_recursive over Segment(Joint(RotZ), Frame::DH(a, alpha, d, home)).
#include <doctest/doctest.h>

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/frames.hpp>
#include <random>

#include "builtin_models.hpp"
#include "kdl_support.hpp"
#include "kincal/chain.hpp"
#include "test_support.hpp"

using namespace kincal;
using kincal::test::toKdl;

TEST_CASE("forward kinematics agrees with Orocos KDL at 1000 random postures per model") {
  for (const char* name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    Chain chain(builtin::byName(name));
    ChainData data(chain);
    std::mt19937_64 rng(11);
    double worst_position = 0.0, worst_rotation = 0.0;
    for (int set = 0; set < 10; ++set) {
      chain.setParameters(test::randomParameters(chain, rng));
      const KDL::Chain kdl = toKdl(chain);
      REQUIRE(static_cast<int>(kdl.getNrOfJoints()) == chain.dof());
      KDL::ChainFkSolverPos_recursive solver(kdl);
      KDL::JntArray q_kdl(kdl.getNrOfJoints());
      for (int trial = 0; trial < 100; ++trial) {
        const Eigen::VectorXd q = test::randomPosture(chain, rng);
        for (int k = 0; k < chain.dof(); ++k) q_kdl(static_cast<unsigned>(k)) = q[k];
        KDL::Frame end;
        REQUIRE(solver.JntToCart(q_kdl, end) >= 0);
        forwardKinematics(chain, data, q);
        const Affine34& T = data.base_T.back();
        for (int i = 0; i < 3; ++i) {
          worst_position = std::max(worst_position, std::abs(T(i, 3) - end.p(i)));
          for (int j = 0; j < 3; ++j) worst_rotation = std::max(worst_rotation, std::abs(T(i, j) - end.M(i, j)));
        }
        // Every intermediate frame too (the joint origins `kincal fk` prints).
        for (int k = 1; k <= chain.rowCount(); ++k) {
          KDL::Frame frame;
          REQUIRE(solver.JntToCart(q_kdl, frame, k) >= 0);
          const Affine34& Tk = data.base_T[static_cast<std::size_t>(k)];
          for (int i = 0; i < 3; ++i) worst_position = std::max(worst_position, std::abs(Tk(i, 3) - frame.p(i)));
        }
      }
    }
    CAPTURE(worst_position);
    CAPTURE(worst_rotation);
    CHECK(worst_position < 1e-9);
    CHECK(worst_rotation < 1e-12);
  }
}
