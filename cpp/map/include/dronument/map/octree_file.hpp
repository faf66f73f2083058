// SPDX-License-Identifier: BSD-3-Clause
// Reading and writing OctoMap .bt / .ot files with the stream checked before OctoMap parses it.
#pragma once

#include <memory>
#include <string>

#include <octomap/OcTree.h>

namespace dronument {

/// Reads an OcTree from a .bt (binary, max-likelihood) or .ot (full) file.
/// The byte stream is walked and bounds-checked first, so a truncated or corrupt file raises
/// std::runtime_error (missing file: std::invalid_argument) instead of reaching OctoMap's parser.
std::unique_ptr<octomap::OcTree> read_octree_file(const std::string& path);

/// Reads an OcTree from the bytes of a .bt (`binary`) or .ot file, checked as read_octree_file
/// checks a file; `name` names the input in error messages.
std::unique_ptr<octomap::OcTree> read_octree_bytes(const std::string& bytes, bool binary,
                                                   const std::string& name);

/// Writes `tree` to `path` (.bt or .ot by extension) through a temporary file and a rename, so a
/// failed write leaves no partial file behind.
void write_octree_file(const octomap::OcTree& tree, const std::string& path);

}  // namespace dronument
