// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/octree_file.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <vector>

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

constexpr int kMaxHeaderLines = 100;

std::vector<std::string> split_words(const std::string& line) {
  std::vector<std::string> words;
  std::istringstream in(line);
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

std::string quoted(const std::string& raw) {
  std::string q = raw.substr(0, 40);
  for (char& c : q)
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  return q;
}

bool all_digits(const std::string& w, size_t max_len) {
  return !w.empty() && w.size() <= max_len &&
         std::all_of(w.begin(), w.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// A plain decimal: digits with at most one point, an optional exponent of up to 3 digits.
bool plain_decimal(const std::string& w) {
  size_t i = 0, digits = 0;
  while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i, ++digits;
  if (i < w.size() && w[i] == '.') {
    ++i;
    while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i, ++digits;
  }
  if (digits == 0) return false;
  if (i < w.size() && (w[i] == 'e' || w[i] == 'E')) {
    ++i;
    if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
    const size_t start = i;
    while (i < w.size() && std::isdigit(static_cast<unsigned char>(w[i]))) ++i;
    if (i == start || i - start > 3) return false;
  }
  return i == w.size();
}

// Parses the text header shared by .bt and .ot files up to and including the "data" line. Only
// the plain layout OctoMap writes is accepted (id, size, res with one value each, then data):
// OctoMap's own header reader takes its words across lines, so anything else could give it a
// node count the checks below never saw.
Header parse_header(const std::string& bytes, const std::string& expected_magic,
                    const std::string& path) {
  if (bytes.compare(0, expected_magic.size(), expected_magic) != 0) {
    throw std::runtime_error("'" + path +
                             "' is not an OctoMap file: expected a first line starting with '" +
                             expected_magic + "'");
  }
  size_t pos = bytes.find('\n');
  pos = pos == std::string::npos ? bytes.size() : pos + 1;
  std::string id, size, res;
  for (int guard = 0; guard < kMaxHeaderLines; ++guard) {
    const size_t end = bytes.find('\n', pos);
    if (end == std::string::npos)
      throw std::runtime_error("'" + path + "' has no 'data' line: truncated or corrupt header");
    const std::string line = bytes.substr(pos, end - pos);
    pos = end + 1;
    const std::vector<std::string> words = split_words(line);
    if (words.empty() || words[0][0] == '#') continue;
    const std::string& key = words[0];
    if (key == "data" && words.size() == 1) {
      if (id.empty() || size.empty() || res.empty())
        throw std::runtime_error("'" + path + "': the header lacks an id, size or res line");
      if (id != "OcTree") {
        throw std::runtime_error("'" + path + "' holds an octree of type '" + quoted(id) +
                                 "'; only OcTree (occupancy) files are supported");
      }
      if (!all_digits(size, 18))
        throw std::runtime_error("'" + path + "': the header's size '" + quoted(size) +
                                 "' is not a node count");
      const double r = plain_decimal(res) ? std::strtod(res.c_str(), nullptr) : 0.0;
      if (!(r > 0.0 && r < 1e6))
        throw std::runtime_error("'" + path + "': the header's res '" + quoted(res) +
                                 "' is not a positive resolution in metres");
      Header h;
      h.id = id;
      h.resolution = r;
      h.num_nodes = std::stoull(size);
      h.data_offset = pos;
      return h;
    }
    std::string* slot = key == "id" ? &id : key == "size" ? &size : key == "res" ? &res : nullptr;
    if (slot == nullptr) {
      throw std::runtime_error("'" + path + "': unexpected header line '" + quoted(line) +
                               "' (an OctoMap header holds id, size, res and data lines)");
    }
    if (words.size() != 2)
      throw std::runtime_error("'" + path + "': the header line '" + key +
                               "' must hold exactly one value");
    if (!slot->empty())
      throw std::runtime_error("'" + path + "': the header gives '" + key + "' twice");
    *slot = words[1];
  }
  throw std::runtime_error("'" + path + "' has no 'data' line in its first " +
                           std::to_string(kMaxHeaderLines) + " header lines");
}

// Walks the node stream of a .bt body: two bytes per inner node, 2 bits per child
// (01 free leaf, 10 occupied leaf, 11 inner node). Counts the nodes it reads.
class BinaryWalker {
 public:
  BinaryWalker(const std::string& bytes, size_t offset) : bytes_(bytes), pos_(offset) {}
  /// False when the stream ends early or goes deeper than OctoMap's levels.
  bool walk(int depth) {
    if (depth == 0) nodes_ = 1;
    if (pos_ + 2 > bytes_.size()) return false;
    const auto lo = static_cast<unsigned char>(bytes_[pos_]);
    const auto hi = static_cast<unsigned char>(bytes_[pos_ + 1]);
    pos_ += 2;
    const unsigned bits = lo | (hi << 8);
    for (int child = 0; child < 8; ++child) {
      const unsigned code = (bits >> (2 * child)) & 3u;
      if (code != 0u) ++nodes_;
      if (code != 3u) continue;
      if (depth + 1 >= kMaxDepth || !walk(depth + 1)) return false;
    }
    return true;
  }
  size_t nodes() const { return nodes_; }

 private:
  const std::string& bytes_;
  size_t pos_;
  size_t nodes_ = 0;
};

// Walks the node stream of a .ot body: a float value and a child bitmask per node. Counts the
// nodes it reads; a leaf's value must be finite.
class FullWalker {
 public:
  FullWalker(const std::string& bytes, size_t offset) : bytes_(bytes), pos_(offset) {}
  bool walk(int depth) {
    if (pos_ + sizeof(float) + 1 > bytes_.size()) return false;
    float value = 0.0f;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(float));
    pos_ += sizeof(float);
    const auto children = static_cast<unsigned char>(bytes_[pos_++]);
    ++nodes_;
    if (children == 0) return std::isfinite(value);
    if (depth >= kMaxDepth) return false;
    for (int child = 0; child < 8; ++child) {
      if (((children >> child) & 1u) && !walk(depth + 1)) return false;
    }
    return true;
  }
  size_t nodes() const { return nodes_; }

 private:
  const std::string& bytes_;
  size_t pos_;
  size_t nodes_ = 0;
};

// Checks the node stream against the header: it ends inside the file, stays within OctoMap's
// levels and holds exactly the header's number of nodes.
template <class Walker>
void check_nodes(const std::string& bytes, const Header& h, const std::string& name) {
  const size_t body = bytes.size() - std::min(bytes.size(), h.data_offset);
  if (h.num_nodes > 4 * body + 1) {  // a .bt node of 2 bytes announces at most 8 children
    throw std::runtime_error("octree file '" + name + "' is truncated or corrupt: its header " +
                             "declares " + std::to_string(h.num_nodes) + " nodes, more than " +
                             std::to_string(body) + " bytes of node stream can hold");
  }
  if (h.num_nodes == 0) return;
  Walker walker(bytes, h.data_offset);
  if (!walker.walk(0)) {
    throw std::runtime_error("octree file '" + name +
                             "' is truncated or corrupt (its node stream ends early, goes deeper "
                             "than 16 levels or holds a non-finite leaf)");
  }
  if (walker.nodes() != h.num_nodes) {
    throw std::runtime_error("octree file '" + name + "' is corrupt: its header declares " +
                             std::to_string(h.num_nodes) + " nodes, its node stream holds " +
                             std::to_string(walker.nodes()));
  }
}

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
  const bool binary = has_suffix(path, ".bt");
  if (!binary && !has_suffix(path, ".ot")) {
    throw std::invalid_argument("unsupported octree file extension for '" + path +
                                "': use .bt or .ot");
  }
  return read_octree_bytes(read_all(path), binary, path);
}

std::unique_ptr<octomap::OcTree> read_octree_bytes(const std::string& bytes, bool binary,
                                                   const std::string& name) {
  if (bytes.empty()) throw std::runtime_error("octree file '" + name + "' is empty");
  if (binary) {
    const Header h = parse_header(bytes, "# Octomap OcTree binary file", name);
    check_nodes<BinaryWalker>(bytes, h, name);
    auto tree = std::make_unique<octomap::OcTree>(h.resolution);
    std::istringstream stream(bytes);
    const QuietOctomap quiet;
    if (!tree->readBinary(stream))
      throw std::runtime_error("OctoMap could not read '" + name + "'" + quiet.said());
    return tree;
  }
  const Header h = parse_header(bytes, "# Octomap OcTree file", name);
  check_nodes<FullWalker>(bytes, h, name);
  std::istringstream stream(bytes);
  const QuietOctomap quiet;
  std::unique_ptr<octomap::AbstractOcTree> abstract(octomap::AbstractOcTree::read(stream));
  auto* tree = dynamic_cast<octomap::OcTree*>(abstract.get());
  if (tree == nullptr) {
    throw std::runtime_error("OctoMap could not read '" + name + "' as an OcTree" + quiet.said());
  }
  abstract.release();
  return std::unique_ptr<octomap::OcTree>(tree);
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
