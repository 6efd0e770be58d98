// An example model plugin a lab would write: a two-joint arm (shoulder flexion, elbow flexion)
// with an upper arm and a forearm, as a kincal model plugin built out of tree. Its DH rows name
// the body parameters they use, and it supplies the defaults `kincal simulate` needs for a model
// that is not a shipped one (the address posture and the backswing), so a simulate config only
// names the model.
#include <kincal/error.hpp>
#include <kincal/model_plugin.hpp>

namespace {

constexpr double kPi = 3.141592653589793;

class ElbowModel final : public kincal::ModelPlugin {
 public:
  kincal::ModelDescription describe(const nlohmann::json& options, const std::string& where) const override {
    if (!options.empty()) throw kincal::ConfigError(where + ": the elbow model takes no options");
    kincal::ModelDescription m;
    m.name = "elbow";
    m.version = "0.2.0";
    m.summary = "planar shoulder and elbow (example plugin)";
    m.parameters = {{"upper_arm", {"L1"}, 330.0, 200.0, 500.0, "shoulder to elbow"},
                    {"forearm", {"L2"}, 340.0, 180.0, 480.0, "elbow to wrist"}};
    //          name        d (mm)        a (mm): by parameter name    alpha home  range of q (rad)
    m.joints = {{"shoulder", kincal::LinearLength{}, m.length("upper_arm"), 0.0, 0.0, -kPi / 2, kPi},
                {"elbow", kincal::LinearLength{}, m.length("forearm"), 0.0, 0.0, 0.0, 2.6}};
    m.gyros = {{"g1", 1, {0, 0, 1}}, {"g2", 2, {0, 0, 1}}};
    m.start_posture = {0.3, 0.8};
    // What a simulated swing uses unless the simulate config says otherwise (rad, one per joint).
    m.simulation.address_rad = {0.3, 0.8};
    m.simulation.backswing_rad = {0.6, 0.6};
    return m;
  }
};

}  // namespace

KINCAL_PLUGIN(ElbowModel, "model", "elbow", "0.2.0", "planar shoulder and elbow (example, built out of tree)")
