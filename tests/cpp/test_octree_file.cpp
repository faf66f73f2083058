// SPDX-License-Identifier: BSD-3-Clause
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <iostream>
#include <sstream>

#include <gtest/gtest.h>

#include "dronument/map/octree_file.hpp"
#include "test_data.hpp"

namespace fs = std::filesystem;
using namespace dronument;

namespace {

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

class OctreeFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("dronument_octree_file_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

octomap::OcTree small_tree() {
  octomap::OcTree tree(0.1);
  for (int i = 0; i < 50; ++i) tree.updateNode(0.1 * i, 0.05 * i, 0.3, true);
  for (int i = 0; i < 50; ++i) tree.updateNode(0.1 * i, 0.05 * i, 1.3, false);
  return tree;
}

}  // namespace

TEST_F(OctreeFileTest, RoundTripsBinaryAndFull) {
  const auto tree = small_tree();
  for (const std::string name : {"a.bt", "a.ot"}) {
    write_octree_file(tree, path(name));
    const auto back = read_octree_file(path(name));
    EXPECT_DOUBLE_EQ(back->getResolution(), 0.1);
    EXPECT_EQ(back->getNumLeafNodes(), tree.getNumLeafNodes()) << name;
    EXPECT_FALSE(fs::exists(path(name) + ".tmp"));
  }
}

TEST_F(OctreeFileTest, MissingFileIsInvalidArgument) {
  EXPECT_THROW(read_octree_file(path("nope.bt")), std::invalid_argument);
}

TEST_F(OctreeFileTest, WrongExtensionIsRejected) {
  write_bytes(path("map.txt"), "hello");
  EXPECT_THROW(read_octree_file(path("map.txt")), std::invalid_argument);
  EXPECT_THROW(write_octree_file(small_tree(), path("map.txt")), std::invalid_argument);
}

TEST_F(OctreeFileTest, NonOctreeContentIsRejected) {
  write_bytes(path("junk.bt"), "this is not an octree\nres 0.1\ndata\n\x01\x02");
  EXPECT_THROW(read_octree_file(path("junk.bt")), std::runtime_error);
  write_bytes(path("empty.bt"), "");
  EXPECT_THROW(read_octree_file(path("empty.bt")), std::runtime_error);
}

TEST_F(OctreeFileTest, EveryTruncationIsDetected) {
  const auto tree = small_tree();
  for (const std::string name : {"t.bt", "t.ot"}) {
    write_octree_file(tree, path(name));
    const std::string bytes = read_bytes(path(name));
    const size_t data = bytes.find("data\n") + 5;
    for (size_t cut = data; cut < bytes.size(); cut += 3) {
      write_bytes(path("cut_" + name), bytes.substr(0, cut));
      EXPECT_THROW(read_octree_file(path("cut_" + name)), std::runtime_error)
          << name << " cut at " << cut;
    }
  }
}

TEST_F(OctreeFileTest, RealBuildingLoads) {
  const std::string geb = dronument::testing::geb079_path();
  if (geb.empty())
    GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
  // Loading is quiet: OctoMap's report of each read does not reach std::cerr.
  std::ostringstream seen;
  std::streambuf* previous = std::cerr.rdbuf(seen.rdbuf());
  const auto tree = read_octree_file(geb);
  std::cerr.rdbuf(previous);
  EXPECT_NEAR(tree->getResolution(), 0.08, 1e-9);
  EXPECT_EQ(seen.str(), "");
  // ... and so is a round trip of the full format.
  write_octree_file(*tree, path("geb.ot"));
  previous = std::cerr.rdbuf(seen.rdbuf());
  const auto back = read_octree_file(path("geb.ot"));
  std::cerr.rdbuf(previous);
  EXPECT_EQ(back->getNumLeafNodes(), tree->getNumLeafNodes());
  EXPECT_EQ(seen.str(), "");
}
