#include "services/recorder/recorder_file.hpp"

#include <ctime>
#include <fstream>

#include <fmt/format.h>
#include <hdf5.h>

namespace marths::recorder {
namespace {

// HDF5 prints its own error stack by default; errors are reported once, by
// FileError, naming the file and the dataset.
struct QuietHdf5 {
  QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};

hid_t check_id(hid_t id, const std::string& what) {
  if (id < 0) throw FileError(what);
  return id;
}
void check_rc(herr_t rc, const std::string& what) {
  if (rc < 0) throw FileError(what);
}

hid_t file_type(ColumnType t) {
  switch (t) {
    case ColumnType::f64: return H5T_IEEE_F64LE;
    case ColumnType::i64: return H5T_STD_I64LE;
    case ColumnType::u64: return H5T_STD_U64LE;
    case ColumnType::i32: return H5T_STD_I32LE;
    case ColumnType::u32: return H5T_STD_U32LE;
    case ColumnType::u8:
    case ColumnType::logical:
    case ColumnType::text: return H5T_STD_U8LE;
  }
  return H5T_STD_U8LE;
}
hid_t mem_type(ColumnType t) {
  switch (t) {
    case ColumnType::f64: return H5T_NATIVE_DOUBLE;
    case ColumnType::i64: return H5T_NATIVE_INT64;
    case ColumnType::u64: return H5T_NATIVE_UINT64;
    case ColumnType::i32: return H5T_NATIVE_INT32;
    case ColumnType::u32: return H5T_NATIVE_UINT32;
    case ColumnType::u8:
    case ColumnType::logical:
    case ColumnType::text: return H5T_NATIVE_UINT8;
  }
  return H5T_NATIVE_UINT8;
}
std::size_t elem_size(ColumnType t) {
  switch (t) {
    case ColumnType::f64:
    case ColumnType::i64:
    case ColumnType::u64: return 8;
    case ColumnType::i32:
    case ColumnType::u32: return 4;
    default: return 1;
  }
}
// MATLAB's class of a dataset: what `load` turns it into.
const char* matlab_class(ColumnType t) {
  switch (t) {
    case ColumnType::f64: return "double";
    case ColumnType::i64: return "int64";
    case ColumnType::u64: return "uint64";
    case ColumnType::i32: return "int32";
    case ColumnType::u32: return "uint32";
    case ColumnType::logical: return "logical";
    default: return "uint8";
  }
}

void set_text_attribute(hid_t obj, const char* name, const std::string& value, const std::string& where) {
  const hid_t type = check_id(H5Tcopy(H5T_C_S1), where);
  herr_t rc = H5Tset_size(type, value.empty() ? 1 : value.size());
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = space >= 0 && rc >= 0 ? H5Acreate2(obj, name, type, space, H5P_DEFAULT, H5P_DEFAULT) : -1;
  rc = attr >= 0 ? H5Awrite(attr, type, value.c_str()) : -1;
  if (attr >= 0) H5Aclose(attr);
  if (space >= 0) H5Sclose(space);
  H5Tclose(type);
  check_rc(rc, fmt::format("{}: cannot write attribute {}", where, name));
}

// The 128-byte MAT-file header in the HDF5 user block: 116 bytes of text,
// 8 of subsystem offset, version 0x0200 and the endian indicator "IM".
void write_mat_header(const std::filesystem::path& path, const std::string& description) {
  char when[64] = {};
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  std::strftime(when, sizeof when, "%a %b %d %H:%M:%S %Y", &tm);
  std::string text = fmt::format("MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: {} HDF5 schema 1.00 .", when);
  (void)description;
  text.resize(116, ' ');
  unsigned char header[128];
  std::memcpy(header, text.data(), 116);
  std::memset(header + 116, 0, 8);
  header[124] = 0x00;
  header[125] = 0x02;
  header[126] = 'I';
  header[127] = 'M';
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(0);
  f.write(reinterpret_cast<const char*>(header), sizeof header);
  f.flush();
  if (!f) throw FileError(fmt::format("{}: cannot write the MAT header", path.string()));
}

}  // namespace

Table::Table(RecordFile* file, std::string name, std::int64_t group)
    : file_(file), name_(std::move(name)), group_(group) {}

int Table::add_column(const std::string& name, ColumnType type, std::size_t width) {
  if (created_) throw FileError(fmt::format("{}: /{}/{} added after the first row", file_->path_.string(), name_, name));
  columns_.push_back({name, type, width, elem_size(type), {}, -1});
  return static_cast<int>(columns_.size()) - 1;
}

void Table::create_datasets() {
  for (Column& c : columns_) {
    const std::string where = fmt::format("{}: /{}/{}", file_->path_.string(), name_, c.name);
    const int rank = c.width > 1 ? 2 : 1;
    const hsize_t dims[2] = {0, c.width};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, c.width};
    // About 32 KiB per chunk: a flush of a 4 kHz topic fills a few.
    const hsize_t chunk_rows = std::max<hsize_t>(64, 32768 / (c.elem * c.width));
    const hsize_t chunk[2] = {chunk_rows, c.width};
    const hid_t space = check_id(H5Screate_simple(rank, dims, maxdims), where + ": dataspace");
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    herr_t rc = dcpl >= 0 ? H5Pset_chunk(dcpl, rank, chunk) : -1;
    // The file is only appended to and never read back while open: a chunk
    // cache of two chunks per dataset is enough (HDF5's default, 1 MiB per
    // dataset, over a hundred datasets, is memory the recorder never needs).
    const hid_t dapl = H5Pcreate(H5P_DATASET_ACCESS);
    rc = rc >= 0 && dapl >= 0 ? H5Pset_chunk_cache(dapl, 13, 2 * chunk_rows * c.width * c.elem, 1.0) : -1;
    c.dataset = rc >= 0 ? H5Dcreate2(group_, c.name.c_str(), file_type(c.type), space, H5P_DEFAULT, dcpl, dapl) : -1;
    if (dapl >= 0) H5Pclose(dapl);
    if (dcpl >= 0) H5Pclose(dcpl);
    H5Sclose(space);
    check_id(c.dataset, where + ": cannot create dataset");
    set_text_attribute(c.dataset, "MATLAB_class", matlab_class(c.type), where);
    if (c.type == ColumnType::logical) {
      // MATLAB reads uint8 as logical only with this flag.
      const hid_t s = H5Screate(H5S_SCALAR);
      const hid_t a = H5Acreate2(c.dataset, "MATLAB_int_decode", H5T_STD_I32LE, s, H5P_DEFAULT, H5P_DEFAULT);
      const int one = 1;
      rc = a >= 0 ? H5Awrite(a, H5T_NATIVE_INT, &one) : -1;
      if (a >= 0) H5Aclose(a);
      H5Sclose(s);
      check_rc(rc, where + ": MATLAB_int_decode");
    }
  }
  created_ = true;
}

void Table::begin_row() {
  if (!created_) create_datasets();
  ++rows_;
}

void Table::put_bytes(int column, ColumnType expect, const void* v) {
  Column& c = columns_.at(static_cast<std::size_t>(column));
  if (c.type != expect) throw FileError(fmt::format("/{}/{}: value of the wrong type", name_, c.name));
  const auto* p = static_cast<const unsigned char*>(v);
  c.pending.insert(c.pending.end(), p, p + c.elem * c.width);
}

void Table::put(int column, const double* v) { put_bytes(column, ColumnType::f64, v); }
void Table::put(int column, const std::int64_t* v) { put_bytes(column, ColumnType::i64, v); }
void Table::put(int column, const std::uint64_t* v) { put_bytes(column, ColumnType::u64, v); }
void Table::put(int column, const std::int32_t* v) { put_bytes(column, ColumnType::i32, v); }
void Table::put(int column, const std::uint32_t* v) { put_bytes(column, ColumnType::u32, v); }
void Table::put(int column, const std::uint8_t* v) { put_bytes(column, ColumnType::u8, v); }
void Table::put_bool(int column, const bool* v) {
  Column& c = columns_.at(static_cast<std::size_t>(column));
  for (std::size_t i = 0; i < c.width; ++i) c.pending.push_back(v[i] ? 1 : 0);
}
void Table::put_text(int column, const char* s) {
  Column& c = columns_.at(static_cast<std::size_t>(column));
  const std::size_t n = strnlen(s, c.width);
  const std::size_t at = c.pending.size();
  c.pending.resize(at + c.width, 0);
  std::memcpy(c.pending.data() + at, s, n);
}

void Table::write_pending() {
  // A topic that never had a sample still gets its (empty) fields.
  if (!created_) create_datasets();
  if (rows_ == written_) return;
  const hsize_t n = rows_ - written_;
  for (Column& c : columns_) {
    const std::string where = fmt::format("{}: /{}/{}", file_->path_.string(), name_, c.name);
    if (c.pending.size() != n * c.width * c.elem) {
      throw FileError(fmt::format("{}: {} bytes buffered for {} rows (a field was not set)", where, c.pending.size(), n));
    }
    const int rank = c.width > 1 ? 2 : 1;
    const hsize_t size[2] = {written_ + n, c.width};
    check_rc(H5Dset_extent(c.dataset, size), where + ": cannot extend");
    const hid_t fspace = check_id(H5Dget_space(c.dataset), where + ": dataspace");
    const hsize_t start[2] = {written_, 0};
    const hsize_t count[2] = {n, c.width};
    herr_t rc = H5Sselect_hyperslab(fspace, H5S_SELECT_SET, start, nullptr, count, nullptr);
    const hid_t mspace = H5Screate_simple(rank, count, nullptr);
    rc = rc >= 0 && mspace >= 0 ? H5Dwrite(c.dataset, mem_type(c.type), mspace, fspace, H5P_DEFAULT, c.pending.data()) : -1;
    if (mspace >= 0) H5Sclose(mspace);
    H5Sclose(fspace);
    check_rc(rc, where + ": cannot write");
    c.pending.clear();
  }
  written_ = rows_;
}

void Table::close() noexcept {
  for (Column& c : columns_)
    if (c.dataset >= 0) H5Dclose(c.dataset);
  columns_.clear();
  if (group_ >= 0) H5Gclose(group_);
  group_ = -1;
}

RecordFile::RecordFile(const std::filesystem::path& path, const std::string& description) : path_(path) {
  static QuietHdf5 quiet;
  const hid_t fcpl = check_id(H5Pcreate(H5P_FILE_CREATE), path.string() + ": H5Pcreate");
  // MAT v7.3: the HDF5 superblock follows a 512-byte user block.
  herr_t rc = H5Pset_userblock(fcpl, 512);
  file_ = rc >= 0 ? H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl, H5P_DEFAULT) : -1;
  H5Pclose(fcpl);
  check_id(file_, fmt::format("{}: cannot create the record file", path.string()));
  check_rc(H5Fflush(file_, H5F_SCOPE_GLOBAL), path.string() + ": flush");
  write_mat_header(path, description);
}

RecordFile::~RecordFile() {
  try {
    close();
  } catch (const std::exception&) {
    // Reported by an explicit close(); a destructor must not throw.
  }
}

Table& RecordFile::table(const std::string& name) {
  auto it = tables_.find(name);
  if (it != tables_.end()) return *it->second;
  const hid_t g = check_id(H5Gcreate2(file_, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                           fmt::format("{}: cannot create group /{}", path_.string(), name));
  // A group is a struct in MATLAB, its datasets the fields.
  set_text_attribute(g, "MATLAB_class", "struct", path_.string() + ": /" + name);
  auto t = std::unique_ptr<Table>(new Table(this, name, g));
  return *tables_.emplace(name, std::move(t)).first->second;
}

void RecordFile::flush() {
  if (file_ < 0) return;
  for (auto& [name, t] : tables_) t->write_pending();
  check_rc(H5Fflush(file_, H5F_SCOPE_GLOBAL), path_.string() + ": H5Fflush");
}

void RecordFile::write_counts(const std::string& group, const std::map<std::string, std::uint64_t>& values) {
  Table& t = table(group);
  std::vector<int> cols;
  for (const auto& [k, v] : values) cols.push_back(t.add_column(k, ColumnType::u64));
  t.begin_row();
  std::size_t i = 0;
  for (const auto& [k, v] : values) t.put1(cols[i++], v);
  flush();
}

void RecordFile::close() {
  if (file_ < 0) return;
  std::string error;
  try {
    flush();
  } catch (const FileError& e) {
    error = e.what();
  }
  for (auto& [name, t] : tables_) t->close();
  tables_.clear();
  const herr_t rc = H5Fclose(file_);
  file_ = -1;
  if (!error.empty()) throw FileError(error);
  check_rc(rc, path_.string() + ": H5Fclose");
}

}  // namespace marths::recorder
