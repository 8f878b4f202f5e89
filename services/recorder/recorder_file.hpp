// The record of a test as a MATLAB v7.3 file: HDF5 behind a 512-byte MAT
// header, one group per topic (a MATLAB struct), one extendible chunked
// dataset per field. Pure HDF5, no DDS: the recorder node feeds it rows.
//
// Crash safety: rows are buffered in memory and written, all datasets at
// once, by flush(), which ends with H5Fflush. Between flushes the file on
// disk is the consistent image of the last flush, so a SIGKILL of the
// recorder loses at most the rows since then (the caller flushes every
// ~0.5 s). The file uses the oldest HDF5 format (no status flags in the
// superblock), so a file whose writer was killed opens without h5clear.
//
// Layout, as h5py sees it: /Target/x is N x 6 (MATLAB, column-major, shows
// it as 6 x N). Strings are uint8 N x width, NUL padded (MATLAB: char(x')).
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace marths::recorder {

struct FileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class ColumnType { f64, i64, u64, i32, u32, u8, logical, text };

class RecordFile;

// One topic: a group of columns that grow together, one row per sample.
class Table {
 public:
  // Declares a column before the first row; `width` values per row.
  int add_column(const std::string& name, ColumnType type, std::size_t width = 1);

  // Row building: begin_row(), then put() for every column in any order.
  void begin_row();
  void put(int column, const double* v);
  void put(int column, const std::int64_t* v);
  void put(int column, const std::uint64_t* v);
  void put(int column, const std::int32_t* v);
  void put(int column, const std::uint32_t* v);
  void put(int column, const std::uint8_t* v);  // u8 column: width raw bytes
  void put_bool(int column, const bool* v);
  void put_text(int column, const char* s);  // one string of up to width bytes
  template <typename T>
  void put1(int column, T v) { put(column, &v); }

  const std::string& name() const noexcept { return name_; }
  std::uint64_t rows() const noexcept { return rows_; }          // appended (buffered or written)
  std::uint64_t rows_written() const noexcept { return written_; }  // on disk as of the last flush

 private:
  friend class RecordFile;
  struct Column {
    std::string name;
    ColumnType type;
    std::size_t width;
    std::size_t elem;  // bytes per value
    std::vector<unsigned char> pending;
    std::int64_t dataset = -1;  // hid_t
  };
  Table(RecordFile* file, std::string name, std::int64_t group);
  void put_bytes(int column, ColumnType expect, const void* v);
  void create_datasets();
  void write_pending();
  void close() noexcept;

  RecordFile* file_;
  std::string name_;
  std::int64_t group_;  // hid_t
  std::vector<Column> columns_;
  std::uint64_t rows_ = 0, written_ = 0;
  bool created_ = false;
};

class RecordFile {
 public:
  // Creates (truncates) `path`; `description` goes into the MAT header text.
  RecordFile(const std::filesystem::path& path, const std::string& description);
  ~RecordFile();
  RecordFile(const RecordFile&) = delete;
  RecordFile& operator=(const RecordFile&) = delete;

  // A new topic group; columns are added to it before its first row.
  Table& table(const std::string& name);

  // Writes every buffered row and flushes the file to disk.
  void flush();

  // A small dataset written once (counts at the end): a named uint64 vector
  // and, beside it, a text attribute naming its entries.
  void write_counts(const std::string& group, const std::map<std::string, std::uint64_t>& values);

  // Flushes and closes; the destructor does it too, without throwing.
  void close();

  const std::filesystem::path& path() const noexcept { return path_; }

 private:
  friend class Table;
  std::filesystem::path path_;
  std::int64_t file_ = -1;  // hid_t
  std::map<std::string, std::unique_ptr<Table>> tables_;
};

}  // namespace marths::recorder
