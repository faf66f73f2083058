// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/octree_file.hpp"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include <octomap/AbstractOcTree.h>

namespace dronument {
namespace {

constexpr int kMaxDepth = 16;  // OctoMap's fixed tree depth

bool has_suffix(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw std::invalid_argument("cannot open octree file '" + path +
                                "': no such file or not readable");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

struct Header {
  std::string id;
  double resolution = 0.0;
  size_t num_nodes = 0;
  size_t data_offset = 0;
};

// Parses the text header shared by .bt and .ot files up to and including the "data" line.
Header parse_header(const std::string& bytes, const std::string& expected_magic,
                    const std::string& path) {
  Header h;
  size_t pos = 0;
  auto next_line = [&](std::string& line) {
    if (pos >= bytes.size()) return false;
    size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    line = bytes.substr(pos, end - pos);
    pos = end + 1;
    return true;
  };
  std::string line;
  if (!next_line(line) || line.compare(0, expected_magic.size(), expected_magic) != 0) {
    throw std::runtime_error("'" + path +
                             "' is not an OctoMap file: expected a first line starting with '" +
                             expected_magic + "'");
  }
  for (int guard = 0; guard < 1000 && next_line(line); ++guard) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream words(line);
    std::string key;
    words >> key;
    if (key == "id") words >> h.id;
    if (key == "res") words >> h.resolution;
    if (key == "size") words >> h.num_nodes;
    if (key == "data") {
      h.data_offset = pos;
      break;
    }
  }
  if (h.data_offset == 0)
    throw std::runtime_error("'" + path + "' has no 'data' line: truncated or corrupt header");
  if (!(h.resolution > 0.0))
    throw std::runtime_error("'" + path + "' has no positive 'res' in its header");
  if (h.id != "OcTree") {
    throw std::runtime_error("'" + path + "' holds an octree of type '" + h.id +
                             "'; only OcTree (occupancy) files are supported");
  }
  return h;
}

// Walks the node stream of a .bt body: two bytes per inner node, 2 bits per child
// (01 occupied leaf, 10 free leaf, 11 inner node).
class BinaryWalker {
 public:
  BinaryWalker(const std::string& bytes, size_t offset) : bytes_(bytes), pos_(offset) {}
  bool walk(int depth) {
    if (pos_ + 2 > bytes_.size()) return false;
    const auto lo = static_cast<unsigned char>(bytes_[pos_]);
    const auto hi = static_cast<unsigned char>(bytes_[pos_ + 1]);
    pos_ += 2;
    const unsigned bits = lo | (hi << 8);
    for (int child = 0; child < 8; ++child) {
      const unsigned code = (bits >> (2 * child)) & 3u;
      if (code != 3u) continue;
      if (depth + 1 >= kMaxDepth || !walk(depth + 1)) return false;
    }
    return true;
  }
  size_t position() const { return pos_; }

 private:
  const std::string& bytes_;
  size_t pos_;
};

// Walks the node stream of a .ot body: a float value and a child bitmask per node.
class FullWalker {
 public:
  FullWalker(const std::string& bytes, size_t offset) : bytes_(bytes), pos_(offset) {}
  bool walk(int depth) {
    if (pos_ + sizeof(float) + 1 > bytes_.size()) return false;
    pos_ += sizeof(float);
    const auto children = static_cast<unsigned char>(bytes_[pos_++]);
    if (children != 0 && depth >= kMaxDepth) return false;
    for (int child = 0; child < 8; ++child) {
      if (((children >> child) & 1u) && !walk(depth + 1)) return false;
    }
    return true;
  }

 private:
  const std::string& bytes_;
  size_t pos_;
};

// OctoMap's library reports every read on std::cerr ("Reading binary octree type ..."). While
// a read runs, std::cerr writes into `text` instead, so a load is quiet and a failure can quote
// what OctoMap said. Reads are serialized: std::cerr is one stream for the whole process.
class QuietOctomap {
 public:
  QuietOctomap() : lock_(mutex()), previous_(std::cerr.rdbuf(text_.rdbuf())) {}
  ~QuietOctomap() { std::cerr.rdbuf(previous_); }
  QuietOctomap(const QuietOctomap&) = delete;
  QuietOctomap& operator=(const QuietOctomap&) = delete;
  std::string said() const {
    const std::string t = text_.str();
    return t.empty() ? "" : " (OctoMap: " + t.substr(0, t.find_last_not_of('\n') + 1) + ")";
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  std::ostringstream text_;
  std::streambuf* previous_;
};

}  // namespace

std::unique_ptr<octomap::OcTree> read_octree_file(const std::string& path) {
  const std::string bytes = read_all(path);
  if (bytes.empty()) throw std::runtime_error("octree file '" + path + "' is empty");
  if (has_suffix(path, ".bt")) {
    const Header h = parse_header(bytes, "# Octomap OcTree binary file", path);
    BinaryWalker walker(bytes, h.data_offset);
    if (h.num_nodes > 0 && !walker.walk(0)) {
      throw std::runtime_error("octree file '" + path +
                               "' is truncated or corrupt (node stream ends early)");
    }
    auto tree = std::make_unique<octomap::OcTree>(h.resolution);
    std::istringstream stream(bytes);
    const QuietOctomap quiet;
    if (!tree->readBinary(stream))
      throw std::runtime_error("OctoMap could not read '" + path + "'" + quiet.said());
    return tree;
  }
  if (has_suffix(path, ".ot")) {
    const Header h = parse_header(bytes, "# Octomap OcTree file", path);
    FullWalker walker(bytes, h.data_offset);
    if (h.num_nodes > 0 && !walker.walk(0)) {
      throw std::runtime_error("octree file '" + path +
                               "' is truncated or corrupt (node stream ends early)");
    }
    std::istringstream stream(bytes);
    const QuietOctomap quiet;
    std::unique_ptr<octomap::AbstractOcTree> abstract(octomap::AbstractOcTree::read(stream));
    auto* tree = dynamic_cast<octomap::OcTree*>(abstract.get());
    if (tree == nullptr) {
      throw std::runtime_error("OctoMap could not read '" + path + "' as an OcTree" + quiet.said());
    }
    abstract.release();
    return std::unique_ptr<octomap::OcTree>(tree);
  }
  throw std::invalid_argument("unsupported octree file extension for '" + path +
                              "': use .bt or .ot");
}

void write_octree_file(const octomap::OcTree& tree, const std::string& path) {
  const bool binary = has_suffix(path, ".bt");
  if (!binary && !has_suffix(path, ".ot")) {
    throw std::invalid_argument("unsupported octree file extension for '" + path +
                                "': use .bt or .ot");
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      throw std::runtime_error("cannot write '" + tmp +
                               "': check that the folder exists and is writable");
    const bool ok = binary ? tree.writeBinaryConst(out) : tree.write(out);
    out.flush();
    if (!ok || !out) {
      std::remove(tmp.c_str());
      throw std::runtime_error("writing octree to '" + tmp + "' failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot move the written octree into place at '" + path + "'");
  }
}

}  // namespace dronument
