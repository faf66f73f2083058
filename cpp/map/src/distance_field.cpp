// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/distance_field.hpp"

#include <cmath>
#include <limits>

namespace dronument {
namespace {

constexpr float kFar = 1e20f;  // squared distance standing for "no site"

// 1-D squared distance transform of samples f[0..n) with stride: d[q] = min_p (q-p)^2 + f[p],
// over the sites p with f[p] < kFar (lower envelope of parabolas). v, z and d are scratch
// buffers of size n, n+1 and n. A line without sites is left as it is.
void edt_1d(float* f, int n, size_t stride, std::vector<int>& v, std::vector<double>& z,
            std::vector<float>& d) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    const double fq = f[q * stride];
    if (fq >= kFar) continue;
    double s = -std::numeric_limits<double>::infinity();
    while (k >= 0) {
      const int p = v[k];
      s = ((fq + double(q) * q) - (double(f[p * stride]) + double(p) * p)) / (2.0 * (q - p));
      if (s > z[k]) break;
      --k;
    }
    ++k;
    v[k] = q;
    z[k] = k == 0 ? -std::numeric_limits<double>::infinity() : s;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  if (k < 0) return;
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const float dq = float(q - v[k]);
    d[q] = dq * dq + f[v[k] * stride];
  }
  for (int q = 0; q < n; ++q) f[q * stride] = d[q];
}

}  // namespace

DistanceField::DistanceField(const VoxelGrid& grid)
    : resolution_m_(grid.resolution_m()), origin_m_(grid.origin_m()), dims_(grid.dims()) {
  const auto& states = grid.states();
  distance_m_.resize(states.size());
  for (size_t i = 0; i < states.size(); ++i) {
    distance_m_[i] = states[i] == static_cast<uint8_t>(CellState::kOccupied) ? 0.0f : kFar;
  }
  const int nx = dims_.x(), ny = dims_.y(), nz = dims_.z();
  const int n_max = std::max(nx, std::max(ny, nz));
  std::vector<int> v(n_max);
  std::vector<double> z(n_max + 1);
  std::vector<float> d(n_max);
  const size_t sx = 1, sy = size_t(nx), sz = size_t(nx) * ny;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) edt_1d(&distance_m_[j * sy + k * sz], nx, sx, v, z, d);
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) edt_1d(&distance_m_[i * sx + k * sz], ny, sy, v, z, d);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) edt_1d(&distance_m_[i * sx + j * sy], nz, sz, v, z, d);
  const float res = float(resolution_m_);
  for (float& value : distance_m_) {
    value = value >= kFar ? std::numeric_limits<float>::infinity() : std::sqrt(value) * res;
  }
}

float DistanceField::lookup(const Vec3& p_map, float outside_m) const {
  const Vec3i c = ((p_map - origin_m_) / resolution_m_).array().floor().cast<int>();
  if ((c.array() < 0).any() || (c.array() >= dims_.array()).any()) return outside_m;
  return distance_m_[(size_t(c.z()) * dims_.y() + c.y()) * dims_.x() + c.x()];
}

}  // namespace dronument
