// The strict YAML field reader of the test definitions, shared by config.cpp
// and config_structure.cpp (internal to marths_core; not an API).
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "common/config.hpp"

namespace marths::config_detail {

// Keys given with --set, so that an unknown one is reported as such.
inline std::set<std::string>& override_keys() {
  static thread_local std::set<std::string> keys;
  return keys;
}

// The strict reader of one YAML mapping: remembers which keys were read so
// that finish() can name the unknown ones.
class Fields {
 public:
  Fields(YAML::Node node, std::string path, const std::string& file)
      : node_(std::move(node)), path_(std::move(path)), file_(file) {
    // "section:" with nothing after it is an empty section.
    if (node_ && !node_.IsMap() && !node_.IsNull()) fail(path_, "must be a mapping of keys to values", node_);
  }

  const std::string& file() const { return file_; }

  bool has(const std::string& key) const { return node_ && node_[key]; }

  [[noreturn]] void fail(const std::string& field, const std::string& what,
                         const YAML::Node& at = YAML::Node()) const {
    // A value given with --set has no line in the file: a line number
    // would point at something the user did not write.
    if (override_keys().count(field)) throw ConfigError(fmt::format("{}: {}: {} (given with --set)", file_, field, what));
    std::string where = file_;
    if (at && at.Mark().line >= 0) where += fmt::format(":{}", at.Mark().line + 1);
    throw ConfigError(fmt::format("{}: {}: {}", where, field, what));
  }

  std::string field(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  YAML::Node raw(const std::string& key) {
    used_.insert(key);
    // Const lookup: a non-const operator[] would insert the missing key.
    const YAML::Node& n = node_;
    if (!n || !n.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    return n[key];
  }

  Fields sub(const std::string& key) { return Fields(raw(key), field(key), file_); }

  double quantity(const YAML::Node& n, const std::string& dimension, const std::string& f) const {
    if (!n.IsScalar()) fail(f, "must be a number or a quantity such as '1 Hz'", n);
    try {
      return parse_quantity(n.as<std::string>(), dimension, f);
    } catch (const ConfigError& e) {
      fail(f, e.what(), n);
    }
  }

  double number(const std::string& key, double def, const std::string& dimension, double lo,
                double hi, bool lo_open = false) {
    const YAML::Node n = raw(key);
    if (!n) return def;
    const double v = quantity(n, dimension, field(key));
    check_range(v, lo, hi, lo_open, field(key), n);
    return v;
  }

  // A scalar applies to all six; a list must have exactly six entries.
  Array6 array6(const std::string& key, const Array6& def, const std::string& dimension,
                double lo, double hi, bool lo_open = false) {
    const YAML::Node n = raw(key);
    if (!n) return def;
    Array6 out{};
    if (n.IsScalar()) {
      if (entry_dimension(dimension, 0) != entry_dimension(dimension, 5)) {
        fail(field(key), "mixes translations and rotations: give a list of 6 (x y z rx ry rz)", n);
      }
      const double v = quantity(n, entry_dimension(dimension, 0), field(key));
      check_range(v, lo, hi, lo_open, field(key), n);
      out.fill(v);
      return out;
    }
    if (!n.IsSequence() || n.size() != 6) {
      fail(field(key), fmt::format("must be one value or a list of 6 (x y z rx ry rz), got {}",
                                   n.IsSequence() ? std::to_string(n.size()) + " values" : "a mapping"),
           n);
    }
    for (std::size_t i = 0; i < 6; ++i) {
      const std::string f = fmt::format("{}[{}]", field(key), i);
      out[i] = quantity(n[i], entry_dimension(dimension, i), f);
      check_range(out[i], lo, hi, lo_open, f, n[i]);
    }
    return out;
  }

  long long integer(const std::string& key, long long def, long long lo, long long hi) {
    const YAML::Node n = raw(key);
    if (!n) return def;
    const std::string s = n.IsScalar() ? n.as<std::string>() : std::string();
    long long v = 0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size()) {
      fail(field(key), fmt::format("'{}' is not an integer", s), n);
    }
    if (v < lo || v > hi) fail(field(key), fmt::format("{} is outside [{}, {}]", v, lo, hi), n);
    return v;
  }

  std::string text(const std::string& key, const std::string& def,
                   const std::vector<std::string>& allowed = {}) {
    const YAML::Node n = raw(key);
    if (!n) return def;
    if (!n.IsScalar()) fail(field(key), "must be a string", n);
    const std::string v = n.as<std::string>();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      fail(field(key), fmt::format("'{}' is not one of: {}", v, fmt::join(allowed, ", ")), n);
    }
    return v;
  }

  // A file that must exist. A path written in the definition is relative to
  // the definition's folder (`base`); one given with --set, to the folder the
  // command was typed in, as the shell would read it.
  std::filesystem::path path(const std::string& key, const std::filesystem::path& base, const std::string& what,
                             bool required) {
    const std::string v = text(key, "");
    if (v.empty()) {
      if (required) fail(field(key), fmt::format("is required ({})", what));
      return {};
    }
    const std::filesystem::path p(v);
    const std::filesystem::path from = override_keys().count(field(key)) ? std::filesystem::current_path() : base;
    const std::filesystem::path abs = p.is_absolute() ? p : (from / p).lexically_normal();
    if (!std::filesystem::exists(abs)) fail(field(key), fmt::format("'{}' does not exist", abs.string()), raw(key));
    // The definition's hash reads every file it names: a device or a FIFO
    // (/dev/zero, /dev/stdin) would never end.
    if (!std::filesystem::is_regular_file(abs)) {
      fail(field(key), fmt::format("'{}' is not a regular file", abs.string()), raw(key));
    }
    return abs;
  }

  bool boolean(const std::string& key, bool def) {
    const YAML::Node n = raw(key);
    if (!n) return def;
    if (!n.IsScalar()) fail(field(key), "must be true or false, not a list or mapping", n);
    try {
      return n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(field(key), fmt::format("'{}' is not true or false", n.Scalar()), n);
    }
  }

  // "pose" and "wrench" are six entries of two kinds: x y z then rx ry rz.
  static std::string entry_dimension(const std::string& dimension, std::size_t i) {
    if (dimension == "pose") return i < 3 ? "length" : "angle";
    if (dimension == "wrench") return i < 3 ? "force" : "moment";
    if (dimension == "stiffness6") return i < 3 ? "stiffness" : "rot_stiffness";
    if (dimension == "mass6") return i < 3 ? "mass" : "inertia";
    if (dimension == "damping6") return i < 3 ? "damping" : "rot_damping";
    return dimension;
  }

  // Every key present must have been read.
  void finish() const {
    if (!node_ || !node_.IsMap()) return;
    for (const auto& kv : node_) {
      // YAML allows a list or a mapping as a key ("? [a, b]: 1"); no key of
      // the schema is one.
      if (!kv.first.IsScalar()) fail(path_.empty() ? "(top level)" : path_, "a key must be a plain name", kv.first);
      const std::string key = kv.first.Scalar();
      if (!used_.count(key)) {
        const bool from_set = override_keys().count(field(key)) > 0;
        fail(field(key),
             fmt::format("unknown key{} (known here: {})", from_set ? ", given with --set" : "",
                         fmt::join(used_, ", ")),
             from_set ? YAML::Node() : kv.first);
      }
    }
  }

 private:
  void check_range(double v, double lo, double hi, bool lo_open, const std::string& f,
                   const YAML::Node& n) const {
    if (!std::isfinite(v)) fail(f, fmt::format("{} is not finite", v), n);
    if ((lo_open ? v <= lo : v < lo) || v > hi) {
      fail(f, fmt::format("{:g} is outside {}{:g}, {:g}] (SI units)", v, lo_open ? "(" : "[", lo, hi), n);
    }
  }

  YAML::Node node_;
  std::string path_;
  std::string file_;
  std::set<std::string> used_;
};

// The `ground_motion` and `structure` sections (config_structure.cpp).
void parse_ground_motion(Fields& top, TestDefinition& t, const std::filesystem::path& base);
void parse_structure(Fields& top, TestDefinition& t, const std::filesystem::path& base);
// Writes the records' and matrices' absolute paths into the canonical YAML.
void store_resolved_paths(YAML::Node root, const TestDefinition& t);

}  // namespace marths::config_detail
