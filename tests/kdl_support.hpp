// The same chain for Orocos KDL, the independent reference of the tests and the benchmarks:
// Segment(Joint(RotZ), Frame::DH(a, alpha, d, home)) per joint, Joint::None for a tool row.
#pragma once

#include <kdl/chain.hpp>
#include <kdl/frames.hpp>

#include "kincal/chain.hpp"

namespace kincal::test {

inline KDL::Chain toKdl(const Chain& chain) {
  KDL::Chain kdl;
  for (int k = 0; k < chain.rowCount(); ++k) {
    const DhJoint& row = chain.row(k);
    const KDL::Joint joint = k < chain.dof() ? KDL::Joint(KDL::Joint::RotZ) : KDL::Joint(KDL::Joint::None);
    kdl.addSegment(KDL::Segment(joint, KDL::Frame::DH(chain.a(k), row.alpha, chain.d(k), row.home)));
  }
  return kdl;
}

}  // namespace kincal::test
