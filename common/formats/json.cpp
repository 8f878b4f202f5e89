#include "common/formats/json.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace marths::formats {

Json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) {
    throw std::runtime_error(std::filesystem::exists(file) ? fmt::format("{}: cannot open", file.string())
                                                           : fmt::format("{}: does not exist", file.string()));
  }
  try {
    return Json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for a number past a double ("1e999").
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", file.string(), e.what()));
  }
}

void write_json(const std::filesystem::path& file, const Json& j) {
  std::ofstream out(file);
  out << j.dump(2) << '\n';
  out.flush();
  if (!out) throw std::runtime_error(fmt::format("{}: cannot write", file.string()));
}

Json number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json matrix(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    Json r = Json::array();
    for (Eigen::Index k = 0; k < m.cols(); ++k) r.push_back(number(m(i, k)));
    rows.push_back(std::move(r));
  }
  return rows;
}

Json array6(const std::array<double, 6>& v) {
  Json a = Json::array();
  for (double x : v) a.push_back(number(x));
  return a;
}

const Json& member(const Json& parent, const std::string& key) {
  static const Json null_value;
  if (!parent.is_object()) return null_value;
  const auto it = parent.find(key);
  return it == parent.end() ? null_value : *it;
}

std::string shown(const Json& v) {
  if (v.is_null()) return "missing or null";
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

double read_number(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_number()) throw std::runtime_error(fmt::format("{}: '{}' is not a number ({})", file, field, shown(v)));
  return v.get<double>();
}

double read_number_or_null(const Json& v, const std::string& file, const std::string& field) {
  if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
  return read_number(v, file, field);
}

int read_int(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_number_integer() || v.get<long long>() < std::numeric_limits<int>::min() ||
      v.get<long long>() > std::numeric_limits<int>::max())
    throw std::runtime_error(fmt::format("{}: '{}' is not an integer ({})", file, field, shown(v)));
  return v.get<int>();
}

std::string read_string(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_string()) throw std::runtime_error(fmt::format("{}: '{}' is not a string ({})", file, field, shown(v)));
  return v.get<std::string>();
}

bool read_bool(const Json& v, const std::string& file, const std::string& field) {
  if (!v.is_boolean()) throw std::runtime_error(fmt::format("{}: '{}' is not true or false ({})", file, field, shown(v)));
  return v.get<bool>();
}

Eigen::MatrixXd read_matrix(const Json& v, const std::string& file, const std::string& field, bool null_is_nan) {
  if (!v.is_array()) throw std::runtime_error(fmt::format("{}: '{}' must be a list of rows ({})", file, field, shown(v)));
  const Eigen::Index rows = static_cast<Eigen::Index>(v.size());
  Eigen::Index cols = -1;
  Eigen::MatrixXd m(rows, 0);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const Json& r = v[static_cast<std::size_t>(i)];
    if (!r.is_array())
      throw std::runtime_error(fmt::format("{}: '{}' row {} is not a list ({})", file, field, i, shown(r)));
    if (cols < 0) {
      cols = static_cast<Eigen::Index>(r.size());
      m.resize(rows, cols);
    } else if (static_cast<Eigen::Index>(r.size()) != cols) {
      throw std::runtime_error(
          fmt::format("{}: '{}' row {} has {} entries, row 0 has {}", file, field, i, r.size(), cols));
    }
    for (Eigen::Index k = 0; k < cols; ++k) {
      const Json& e = r[static_cast<std::size_t>(k)];
      if (null_is_nan && e.is_null()) {
        m(i, k) = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      if (!e.is_number())
        throw std::runtime_error(fmt::format("{}: '{}'[{}][{}] is not a number ({})", file, field, i, k, shown(e)));
      m(i, k) = e.get<double>();
    }
  }
  return m;
}

std::array<double, 6> read_array6(const Json& v, const std::string& file, const std::string& field,
                                  bool scalar_fills) {
  std::array<double, 6> out{};
  if (scalar_fills && v.is_number()) {
    out.fill(v.get<double>());
    return out;
  }
  if (!v.is_array() || v.size() != 6)
    throw std::runtime_error(
        fmt::format("{}: '{}' must be a list of 6 numbers (x y z rx ry rz) ({})", file, field, shown(v)));
  for (std::size_t i = 0; i < 6; ++i) out[i] = read_number(v[i], file, fmt::format("{}[{}]", field, i));
  return out;
}

}  // namespace marths::formats
