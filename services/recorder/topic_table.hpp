// One topic's table in the record, declared as the list of the IDL fields it
// keeps: the column's type and width come from the field's C type, so the
// schema reads like the IDL and a new field is one line.
//
//   TopicTable<marths_Target>(file.table("Target"))
//       .field("step", &marths_Target::step)   // u64
//       .field("x", &marths_Target::x);        // f64 x 6
//
// Every table also carries the DDS source timestamp and the time the sample
// was taken (see add()).
#pragma once

#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

#include <dds/dds.h>

#include "services/recorder/recorder_file.hpp"

namespace marths::recorder {

namespace detail {

template <typename V>
struct Stored {  // how a scalar field is kept
  static_assert(std::is_arithmetic_v<V> || std::is_enum_v<V>, "a recorded field is a number, an enum or an array");
  using type = std::conditional_t<std::is_enum_v<V>, std::int32_t, V>;
  static constexpr ColumnType column() {
    using T = type;
    if constexpr (std::is_same_v<T, std::int32_t>) return ColumnType::i32;
    else if constexpr (std::is_same_v<T, std::uint32_t>) return ColumnType::u32;
    else if constexpr (std::is_same_v<T, std::int64_t>) return ColumnType::i64;
    else if constexpr (std::is_same_v<T, std::uint64_t>) return ColumnType::u64;
    else if constexpr (std::is_same_v<T, double>) return ColumnType::f64;
    else if constexpr (std::is_same_v<T, bool>) return ColumnType::logical;
    else static_assert(!sizeof(T), "no column type for this field");
  }
};

template <typename T>
void put_values(Table& t, int col, const T* v) {
  if constexpr (std::is_same_v<T, bool>) t.put_bool(col, v);
  else t.put(col, v);
}

}  // namespace detail

template <typename S>
class TopicTable {
 public:
  using Put = std::function<void(Table&, int, const S&)>;

  explicit TopicTable(Table& t) : t_(&t) {
    source_ = t.add_column("source_time_ns", ColumnType::i64);  // DDS source timestamp
    recv_ = t.add_column("recv_time_ns", ColumnType::i64);      // CLOCK_REALTIME when taken
  }

  // A field of the sample: a number or enum (one value), an array of
  // numbers (its length), or a char array (text of that many bytes).
  template <typename M>
  TopicTable& field(const std::string& name, M S::*m) {
    if constexpr (std::is_array_v<M> && std::is_same_v<std::remove_extent_t<M>, char>) {
      return column(name, ColumnType::text, std::extent_v<M>, [m](Table& t, int c, const S& s) { t.put_text(c, s.*m); });
    } else if constexpr (std::is_array_v<M>) {
      using E = std::remove_extent_t<M>;
      static_assert(std::is_same_v<typename detail::Stored<E>::type, E>, "an array field of numbers");
      return column(name, detail::Stored<E>::column(), std::extent_v<M>,
                    [m](Table& t, int c, const S& s) { detail::put_values(t, c, s.*m); });
    } else {
      using V = typename detail::Stored<M>::type;
      return column(name, detail::Stored<M>::column(), 1,
                    [m](Table& t, int c, const S& s) { t.put1<V>(c, static_cast<V>(s.*m)); });
    }
  }

  // A number inside a nested struct of the sample.
  template <typename A, typename M>
  TopicTable& field(const std::string& name, A S::*outer, M A::*inner) {
    using V = typename detail::Stored<M>::type;
    return column(name, detail::Stored<M>::column(), 1,
                  [outer, inner](Table& t, int c, const S& s) { t.put1<V>(c, static_cast<V>((s.*outer).*inner)); });
  }

  // One field of every element of an array of structs: a row of N values,
  // or, for a char array of K, N x K raw bytes (NUL padded).
  template <typename A, std::size_t N, typename M>
  TopicTable& each(const std::string& name, A (S::*array)[N], M A::*inner) {
    if constexpr (std::is_array_v<M>) {
      static_assert(std::is_same_v<std::remove_extent_t<M>, char>, "arrays inside arrays only as text");
      constexpr std::size_t K = std::extent_v<M>;
      return column(name, ColumnType::u8, N * K, [array, inner](Table& t, int c, const S& s) {
        std::uint8_t bytes[N * K] = {};
        for (std::size_t k = 0; k < N; ++k) std::memcpy(bytes + K * k, ((s.*array)[k]).*inner, strnlen(((s.*array)[k]).*inner, K - 1));
        t.put(c, bytes);
      });
    } else {
      using V = typename detail::Stored<M>::type;
      return column(name, detail::Stored<M>::column(), N, [array, inner](Table& t, int c, const S& s) {
        V values[N];
        for (std::size_t k = 0; k < N; ++k) values[k] = static_cast<V>(((s.*array)[k]).*inner);
        detail::put_values(t, c, values);
      });
    }
  }

  // A column computed from the sample some other way.
  TopicTable& column(const std::string& name, ColumnType type, std::size_t width, Put put) {
    columns_.push_back({t_->add_column(name, type, width), std::move(put)});
    return *this;
  }

  void add(const S& s, const dds_sample_info_t& info, std::int64_t recv_ns) const {
    t_->begin_row();
    for (const auto& [c, put] : columns_) put(*t_, c, s);
    t_->put1<std::int64_t>(source_, info.source_timestamp);
    t_->put1<std::int64_t>(recv_, recv_ns);
  }

  const Table& table() const noexcept { return *t_; }

 private:
  struct Column {
    int index;
    Put put;
  };
  Table* t_;
  int source_ = -1, recv_ = -1;
  std::vector<Column> columns_;
};

}  // namespace marths::recorder
