/// @file
/// The description of a body model: a standard Denavit–Hartenberg table whose lengths are linear
/// functions of named body parameters, plus bounds, ranges of motion and gyro mounts.
/// A description is plain data: model plugins return one, `Chain` turns it into kinematics.
#pragma once

#include <Eigen/Core>
#include <initializer_list>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace kincal {

/// A length (mm) that is `constant + Σ coefficient·parameter`. The four-DOF model's last link is
/// `1·forearm + 1·club`; a fixed length is a constant with no terms.
struct LinearLength {
  double constant_mm = 0.0;                         ///< constant part, mm
  std::vector<std::pair<int, double>> terms;        ///< (parameter index, coefficient)

  /// Evaluates the length for the given parameter values (mm).
  double evaluate(const double* parameters) const;
  /// True when the length depends on no parameter.
  bool isConstant() const { return terms.empty(); }
};

/// One named body parameter, a length in mm.
struct BodyParameter {
  std::string name;                  ///< anatomical name, e.g. "shoulder_height"
  std::vector<std::string> aliases;  ///< the thesis symbols for this model, e.g. "d1"
  double default_mm = 0.0;           ///< the thesis subject's value
  double lower_mm = 0.0;             ///< lowest plausible value (bound for estimation)
  double upper_mm = 0.0;             ///< highest plausible value
  std::string summary;               ///< one line: what the length is
};

/// One DH row: `A = Rz(theta)·Tz(d)·Tx(a)·Rx(alpha)` with `theta = home + offset + scale·q`.
struct DhJoint {
  std::string name;         ///< e.g. "waist_rotation"
  LinearLength d;           ///< offset along z_{k-1}, mm
  LinearLength a;           ///< length along x_k, mm
  double alpha = 0.0;       ///< twist about x_k, rad
  double home = 0.0;        ///< theta at q = 0, rad
  double q_min = -3.141592653589793;  ///< anatomical range of motion of q, rad
  double q_max = 3.141592653589793;   ///< anatomical range of motion of q, rad
};

/// A single-axis gyro: it sits on link `link` (1-based: the link that joint `link` moves, which
/// carries DH frame `link`) and measures the absolute angular rate of that link about `axis`,
/// a unit vector in frame `link`.
struct GyroMount {
  std::string name;         ///< e.g. "g1_waist"
  int link = 1;             ///< 1-based link index
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit axis in the link's frame
};

/// What a simulator (the `virtual_subject` sensor) uses for this model when a subject's config
/// does not say. Every list is empty (none) or has one value per joint, rad. A model plugin sets
/// them in `describe()`; a `dh_table` model reads them from its `simulation` object.
struct SimulationDefaults {
  std::vector<double> backswing_rad;     ///< `swing.backswing_rad`: the displacement from address to the top
  std::vector<double> address_rad;       ///< `address_q`: the posture at address (without `ball_mm`)
  std::vector<double> follow_through_rad;  ///< the extra displacement of `"follow_through": "full"`

  /// True when no default is given.
  bool empty() const { return backswing_rad.empty() && address_rad.empty() && follow_through_rad.empty(); }
};

/// A complete model description.
struct ModelDescription {
  std::string name;                       ///< plugin name, e.g. "dh6"
  std::string version;                    ///< description version
  std::string summary;                    ///< one line
  std::vector<BodyParameter> parameters;  ///< the body parameters, in order
  std::vector<DhJoint> joints;            ///< the DH rows, base to end
  std::vector<GyroMount> gyros;           ///< default gyro mounts
  /// An optional fixed last row with no joint (its `home` is its constant theta; its range is
  /// ignored): how the eleven-DOF model keeps the club after dropping the club's roll joint.
  std::optional<DhJoint> tool;
  std::vector<double> start_posture;      ///< a natural start posture for IK (rad), size dof or empty
  SimulationDefaults simulation;          ///< defaults for simulating a subject on this model

  /// Number of joints.
  int dof() const { return static_cast<int>(joints.size()); }
  /// Default parameter values (mm), in order.
  Eigen::VectorXd defaults() const;
  /// Index of a parameter by name or alias; -1 when unknown.
  int parameterIndex(const std::string& name_or_alias) const;
  /// The length `constant_mm + Σ coefficient·parameter` with the parameters named (name or alias),
  /// for a plugin's `describe()` after `parameters` is set: `m.length("upper_arm")`,
  /// `m.length({{"forearm", 1.0}, {"club", 1.0}})`. Throws ConfigError naming an unknown name and
  /// the known ones. (The index form, `LinearLength{0.0, {{index, 1.0}}}`, stays valid.)
  LinearLength length(const std::string& parameter) const;
  LinearLength length(std::initializer_list<std::pair<std::string, double>> terms, double constant_mm = 0.0) const;
  /// Comma-separated parameter names, for messages.
  std::string parameterList() const;
  /// Every consistency problem, each starting with its JSON pointer in the dh_table format.
  std::vector<std::string> problems() const;
  /// Checks the description's consistency; throws InputError naming `where` and every problem.
  void validate(const std::string& where) const;
};

/// Reads a model description from JSON (the `dh_table` format, see README); `where` prefixes
/// every error (a file name or JSON pointer). Throws ConfigError.
ModelDescription modelDescriptionFromJson(const nlohmann::json& j, const std::string& where);
/// Writes a model description as JSON in the format `modelDescriptionFromJson` reads.
nlohmann::json modelDescriptionToJson(const ModelDescription& model);

/// The gyro axis that measures joint `joint`'s rate directly: z_{joint-1} expressed in frame
/// `joint`, which is constant: (0, sin alpha, cos alpha).
Eigen::Vector3d jointAxisInLink(const ModelDescription& model, int joint);

}  // namespace kincal
