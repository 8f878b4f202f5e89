// JSON in and out for the design's files (marths sysid's model.json, marths
// design's controller file): read with yaml-cpp (a JSON document is a YAML
// flow mapping), matrices as lists of rows, written with 17 digits.
#pragma once

#include <filesystem>
#include <string>

#include <Eigen/Dense>
#include <yaml-cpp/yaml.h>

namespace marths::design {

// Throws naming the file if it is missing or not valid JSON.
YAML::Node load_json(const std::filesystem::path& file);

// A list of rows of numbers; throws naming the file, the key and the entry.
Eigen::MatrixXd read_matrix(const YAML::Node& n, const std::string& file, const std::string& key);

// A JSON list of rows, each on its own line with `indent` spaces before it.
std::string json_matrix(const Eigen::MatrixXd& m, int indent = 6);

}  // namespace marths::design
