// Reading a record (recorder_file.hpp's MATLAB v7.3 / HDF5 layout) back, for
// the offline procedures that work on it (`marths calibrate` fits on its
// DaqSample and ReferencePose tables). Pure HDF5, no DDS. Every failure
// throws FileError naming the file, the table and the column.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "services/recorder/recorder_file.hpp"

namespace marths::recorder {

class RecordReader {
 public:
  explicit RecordReader(const std::filesystem::path& file);
  ~RecordReader();
  RecordReader(const RecordReader&) = delete;
  RecordReader& operator=(const RecordReader&) = delete;

  bool has_table(const std::string& table) const;
  // Rows of `table`.`column` (0 for a table without rows) and its width.
  std::uint64_t rows(const std::string& table, const std::string& column) const;
  // A column as row-major values (rows x width), converted by HDF5 from the
  // stored type; `width` must be the stored width.
  std::vector<double> doubles(const std::string& table, const std::string& column, std::size_t width) const;
  std::vector<std::uint64_t> u64(const std::string& table, const std::string& column) const;
  std::vector<std::int32_t> i32(const std::string& table, const std::string& column) const;
  // A text column (NUL padded) as strings.
  std::vector<std::string> text(const std::string& table, const std::string& column) const;

  const std::filesystem::path& path() const noexcept { return path_; }

 private:
  // A numeric column of `width` values per row, of the HDF5 memory type `type`.
  template <typename T>
  std::vector<T> numbers(const std::string& table, const std::string& column, std::int64_t type,
                         std::uint64_t width) const;
  std::int64_t open_dataset(const std::string& table, const std::string& column, std::uint64_t& rows,
                            std::uint64_t& width) const;
  std::filesystem::path path_;
  std::int64_t file_ = -1;  // hid_t
};

}  // namespace marths::recorder
