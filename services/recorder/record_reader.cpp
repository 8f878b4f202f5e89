#include "services/recorder/record_reader.hpp"

#include <hdf5.h>

#include <fmt/format.h>

namespace marths::recorder {

RecordReader::RecordReader(const std::filesystem::path& file) : path_(file) {
  if (!std::filesystem::is_regular_file(file)) throw FileError(fmt::format("{}: no such record", file.string()));
  H5E_BEGIN_TRY { file_ = H5Fopen(file.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT); }
  H5E_END_TRY;
  if (file_ < 0) throw FileError(fmt::format("{}: not a readable record (HDF5 / MATLAB v7.3)", file.string()));
}

RecordReader::~RecordReader() {
  if (file_ >= 0) H5Fclose(file_);
}

bool RecordReader::has_table(const std::string& table) const {
  htri_t r = 0;
  H5E_BEGIN_TRY { r = H5Lexists(file_, table.c_str(), H5P_DEFAULT); }
  H5E_END_TRY;
  return r > 0;
}

std::int64_t RecordReader::open_dataset(const std::string& table, const std::string& column, std::uint64_t& rows,
                                        std::uint64_t& width) const {
  const std::string where = fmt::format("{}: /{}/{}", path_.string(), table, column);
  if (!has_table(table)) throw FileError(fmt::format("{}: the record has no table {}", path_.string(), table));
  hid_t d = -1;
  H5E_BEGIN_TRY { d = H5Dopen2(file_, (table + "/" + column).c_str(), H5P_DEFAULT); }
  H5E_END_TRY;
  if (d < 0) throw FileError(fmt::format("{}: no such column", where));
  const hid_t space = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(space);
  hsize_t dims[2] = {0, 1};
  if (rank < 1 || rank > 2 || H5Sget_simple_extent_dims(space, dims, nullptr) < 0) {
    H5Sclose(space);
    H5Dclose(d);
    throw FileError(fmt::format("{}: rank {} (a column is N or N x width)", where, rank));
  }
  H5Sclose(space);
  rows = dims[0];
  width = rank == 2 ? dims[1] : 1;
  return d;
}

std::uint64_t RecordReader::rows(const std::string& table, const std::string& column) const {
  std::uint64_t n = 0, w = 0;
  H5Dclose(open_dataset(table, column, n, w));
  return n;
}

namespace {

template <typename T>
std::vector<T> read_all(hid_t d, hid_t mem_type, std::uint64_t n, std::uint64_t w, const std::string& where) {
  std::vector<T> v(n * w);
  herr_t rc = 0;
  if (n > 0) {
    H5E_BEGIN_TRY { rc = H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()); }
    H5E_END_TRY;
  }
  H5Dclose(d);
  if (rc < 0) throw FileError(fmt::format("{}: cannot read it", where));
  return v;
}

}  // namespace

template <typename T>
std::vector<T> RecordReader::numbers(const std::string& table, const std::string& column, std::int64_t type,
                                     std::uint64_t width) const {
  std::uint64_t n = 0, w = 0;
  const hid_t d = open_dataset(table, column, n, w);
  const std::string where = fmt::format("{}: /{}/{}", path_.string(), table, column);
  if (w != width) {
    H5Dclose(d);
    throw FileError(fmt::format("{}: {} values per row, expected {}", where, w, width));
  }
  return read_all<T>(d, type, n, w, where);
}

std::vector<double> RecordReader::doubles(const std::string& table, const std::string& column,
                                          std::size_t width) const {
  return numbers<double>(table, column, H5T_NATIVE_DOUBLE, width);
}

std::vector<std::uint64_t> RecordReader::u64(const std::string& table, const std::string& column) const {
  return numbers<std::uint64_t>(table, column, H5T_NATIVE_UINT64, 1);
}

std::vector<std::int32_t> RecordReader::i32(const std::string& table, const std::string& column) const {
  return numbers<std::int32_t>(table, column, H5T_NATIVE_INT32, 1);
}

std::vector<std::string> RecordReader::text(const std::string& table, const std::string& column) const {
  std::uint64_t n = 0, w = 0;
  const hid_t d = open_dataset(table, column, n, w);
  const std::string where = fmt::format("{}: /{}/{}", path_.string(), table, column);
  const std::vector<std::uint8_t> bytes = read_all<std::uint8_t>(d, H5T_NATIVE_UINT8, n, w, where);
  std::vector<std::string> out;
  out.reserve(n);
  for (std::uint64_t r = 0; r < n; ++r) {
    const char* p = reinterpret_cast<const char*>(bytes.data() + r * w);
    out.emplace_back(p, strnlen(p, w));
  }
  return out;
}

}  // namespace marths::recorder
