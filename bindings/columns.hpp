// SPDX-License-Identifier: BSD-3-Clause
// Output records as columns: one NumPy array per quantity, the first axis the record's index.
#pragma once

#include <string>
#include <type_traits>
#include <vector>

#include "common.hpp"

namespace dronument::bindings {

/// Columns of `records[from:]`: `add("t_s", [](const R& r) { return r.t_s; })` makes a float64
/// array of N; integers and enums become int32, bools bool, Eigen vectors N x R and matrices
/// N x R x C (float64). `dict()` returns the columns by name.
template <typename Record>
class Columns {
 public:
  explicit Columns(const std::vector<Record>& records, size_t from = 0)
      : records_(records), from_(std::min(from, records.size())) {}

  template <typename Get>
  Columns& add(const char* name, Get get) {
    using T = std::decay_t<decltype(get(std::declval<const Record&>()))>;
    out_[name] = column<T>(get);
    return *this;
  }

  py::dict dict() const { return out_; }

 private:
  size_t size() const { return records_.size() - from_; }

  template <typename T, typename Get>
  py::array column(const Get& get) const {
    const py::ssize_t n = py::ssize_t(size());
    if constexpr (std::is_same_v<T, bool>) {
      return fill<bool>({n}, [&](const Record& r, bool* out) { *out = get(r); });
    } else if constexpr (std::is_enum_v<T> || std::is_integral_v<T>) {
      return fill<int32_t>({n}, [&](const Record& r, int32_t* out) { *out = int32_t(get(r)); });
    } else if constexpr (std::is_floating_point_v<T>) {
      return fill<double>({n}, [&](const Record& r, double* out) { *out = double(get(r)); });
    } else {
      constexpr py::ssize_t rows = T::RowsAtCompileTime, cols = T::ColsAtCompileTime;
      static_assert(rows > 0 && cols > 0, "Columns: fixed-size Eigen types only");
      std::vector<py::ssize_t> shape =
          cols == 1 ? std::vector<py::ssize_t>{n, rows} : std::vector<py::ssize_t>{n, rows, cols};
      return fill<double>(shape, [&](const Record& r, double* out) {
        const T m = get(r);
        for (py::ssize_t i = 0; i < rows; ++i)
          for (py::ssize_t j = 0; j < cols; ++j) *out++ = m(i, j);
      });
    }
  }

  // An array of `shape` whose k-th block of shape[1:] is written by `write(records_[from_ + k])`.
  template <typename Element, typename Write>
  py::array fill(const std::vector<py::ssize_t>& shape, const Write& write) const {
    py::array_t<Element> a(shape);
    const py::ssize_t block = a.size() / std::max<py::ssize_t>(shape[0], 1);
    Element* data = a.mutable_data();
    for (size_t k = 0; k < size(); ++k) write(records_[from_ + k], data + py::ssize_t(k) * block);
    return std::move(a);
  }

  const std::vector<Record>& records_;
  size_t from_;
  py::dict out_;
};

}  // namespace dronument::bindings
