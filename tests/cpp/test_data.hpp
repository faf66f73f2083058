// SPDX-License-Identifier: BSD-3-Clause
// Locating the shared real data for tests: $DRONUMENT_DATA, else ../shared/data beside the
// source tree, else Debian's copy of OctoMap's sample files.
#pragma once

#include <cstdlib>
#include <fstream>
#include <string>

namespace dronument::testing {

inline bool file_exists(const std::string& path) {
  return std::ifstream(path).good();
}

/// Path of geb079.bt, or "" when no copy is found.
inline std::string geb079_path() {
  std::string candidates[3];
  if (const char* data = std::getenv("DRONUMENT_DATA"))
    candidates[0] = std::string(data) + "/octomap/geb079.bt";
  if (const char* src = std::getenv("DRONUMENT_SOURCE_DIR")) {
    candidates[1] = std::string(src) + "/../shared/data/octomap/geb079.bt";
  }
  candidates[2] = "/usr/share/doc/liboctomap-dev/examples/data/geb079.bt";
  for (const auto& c : candidates) {
    if (!c.empty() && file_exists(c)) return c;
  }
  return "";
}

}  // namespace dronument::testing
