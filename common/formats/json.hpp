// JSON in and out for marths' files (nlohmann-json). Members keep the order
// they are written in (ordered_json), so a file reads top-down as before.
// Doubles are written in the shortest form that reads back to the same bits;
// a non-finite double is written as null (JSON has no infinity or NaN).
// Read errors throw std::runtime_error naming the file, the field and the
// offending value.
#pragma once

#include <array>
#include <filesystem>
#include <string>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

namespace marths::formats {

using Json = nlohmann::ordered_json;

// Throws naming the file if it is missing or not valid JSON.
Json read_json(const std::filesystem::path& file);
// Indented two spaces, one trailing newline. Throws naming the file.
void write_json(const std::filesystem::path& file, const Json& j);

// A number, or null where it is not finite.
Json number(double v);
// A list of rows of numbers.
Json matrix(const Eigen::MatrixXd& m);
Json array6(const std::array<double, 6>& v);

// Readers of one field: `field` is its path in the file ("feedback.Ad"),
// for the message. A missing member is the null `j[key]` would give.
const Json& member(const Json& parent, const std::string& key);
double read_number(const Json& v, const std::string& file, const std::string& field);
// A number, or null read as NaN (what number() writes for a non-finite value).
double read_number_or_null(const Json& v, const std::string& file, const std::string& field);
int read_int(const Json& v, const std::string& file, const std::string& field);
std::string read_string(const Json& v, const std::string& file, const std::string& field);
bool read_bool(const Json& v, const std::string& file, const std::string& field);
// A list of rows, all of one length; empty rows give an n x 0 matrix.
// `null_is_nan`: null entries (non-finite values as written) read as NaN.
Eigen::MatrixXd read_matrix(const Json& v, const std::string& file, const std::string& field,
                            bool null_is_nan = false);
// Six numbers; `scalar_fills`: one number stands for all six.
std::array<double, 6> read_array6(const Json& v, const std::string& file, const std::string& field,
                                  bool scalar_fills = false);

// The value as it appears in a message (short: long values are cut).
std::string shown(const Json& v);

}  // namespace marths::formats
