// SPDX-License-Identifier: BSD-3-Clause
// libFuzzer target for the OctoMap file reader: any bytes given as a .bt (OCTREE_BINARY=1) or
// .ot (OCTREE_BINARY=0) file either give a tree or raise the reader's std::runtime_error or
// std::invalid_argument. Anything else (another exception, a crash, a leak, undefined
// behaviour under the sanitizers) is a finding.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "dronument/map/octree_file.hpp"

#ifndef OCTREE_BINARY
#error "define OCTREE_BINARY as 1 (.bt) or 0 (.ot)"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const auto tree = dronument::read_octree_bytes(bytes, OCTREE_BINARY != 0, "input");
    // A tree that loads is walked as the map code walks it.
    size_t leaves = 0;
    for (auto it = tree->begin_leafs(), end = tree->end_leafs(); it != end; ++it) ++leaves;
    (void)leaves;
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
