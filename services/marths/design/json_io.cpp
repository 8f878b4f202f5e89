#include "services/marths/design/json_io.hpp"

#include <stdexcept>

#include <fmt/format.h>

namespace marths::design {

Eigen::MatrixXd read_matrix(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n || !n.IsSequence()) throw std::runtime_error(fmt::format("{}: '{}' must be a list of rows", file, key));
  const Eigen::Index rows = static_cast<Eigen::Index>(n.size());
  Eigen::Index cols = -1;
  Eigen::MatrixXd m;
  for (Eigen::Index i = 0; i < rows; ++i) {
    const YAML::Node r = n[static_cast<std::size_t>(i)];
    if (!r.IsSequence()) throw std::runtime_error(fmt::format("{}: '{}' row {} is not a list", file, key, i));
    if (cols < 0) {
      cols = static_cast<Eigen::Index>(r.size());
      m.resize(rows, cols);
    } else if (static_cast<Eigen::Index>(r.size()) != cols) {
      throw std::runtime_error(
          fmt::format("{}: '{}' row {} has {} entries, row 0 has {}", file, key, i, r.size(), cols));
    }
    for (Eigen::Index j = 0; j < cols; ++j) {
      try {
        m(i, j) = r[static_cast<std::size_t>(j)].as<double>();
      } catch (const YAML::Exception&) {
        throw std::runtime_error(fmt::format("{}: '{}'[{}][{}] is not a number", file, key, i, j));
      }
    }
  }
  return m;
}

YAML::Node load_json(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) throw std::runtime_error(fmt::format("{}: does not exist", file.string()));
  try {
    return YAML::LoadFile(file.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", file.string(), e.what()));
  }
}

std::string json_matrix(const Eigen::MatrixXd& m, int indent) {
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  std::string s = "[";
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    s += (i ? ",\n" : "\n") + pad + "[";
    for (Eigen::Index j = 0; j < m.cols(); ++j) s += fmt::format("{}{:.17g}", j ? ", " : "", m(i, j));
    s += "]";
  }
  return s + "]";
}

}  // namespace marths::design
