// SPDX-License-Identifier: BSD-3-Clause
#include <cstdio>
#include <cstdlib>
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

TEST(OctreeBytes, HeadersOctoMapWouldReadDifferentlyAreRefused) {
  const std::string ff(4096, '\xff');  // every child an inner node, as deep as the bytes go
  const std::string magic = "# Octomap OcTree binary file\n";
  // OctoMap takes its header's words across lines: a size on the res line would reach it
  // unchecked (it recursed until the stack ran out).
  EXPECT_THROW(read_octree_bytes(magic + "id OcTree\nres 0.1 size 5\ndata\n" + ff, true, "a"),
               std::runtime_error);
  EXPECT_THROW(read_octree_bytes(magic + "id OcTree\nsize\nres 0.1\ndata\n" + ff, true, "b"),
               std::runtime_error);
  EXPECT_THROW(
      read_octree_bytes(magic + "id OcTree\nsize 1\nsize 1\nres 0.1\ndata\n" + ff, true, "c"),
      std::runtime_error);
  EXPECT_THROW(read_octree_bytes(magic + "id OcTree\nsize 1\nres nan\ndata\n" + ff, true, "d"),
               std::runtime_error);
  EXPECT_THROW(read_octree_bytes(magic + "id OcTree\nsize 1\nres 0.1\nbogus 3\ndata\n", true, "e"),
               std::runtime_error);
  // A node stream deeper than OctoMap's 16 levels, and a count the stream does not hold.
  EXPECT_THROW(read_octree_bytes(magic + "id OcTree\nsize 33\nres 0.1\ndata\n" + ff, true, "f"),
               std::runtime_error);
  const std::string one_leaf = std::string("\x02\x00", 2);  // the root with one occupied leaf
  EXPECT_EQ(read_octree_bytes(magic + "id OcTree\nsize 2\nres 0.1\ndata\n" + one_leaf, true, "g")
                ->getNumLeafNodes(),
            1u);
  EXPECT_THROW(
      read_octree_bytes(magic + "id OcTree\nsize 3\nres 0.1\ndata\n" + one_leaf, true, "h"),
      std::runtime_error);
  try {
    read_octree_bytes(magic + "id OcTree\nres 0.1 size 5\ndata\n", true, "named.bt");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("named.bt"), std::string::npos) << e.what();
  }
}

// Every seed of the fuzz corpus loads, and every input kept in fuzz/regressions loads or fails
// with the reader's own errors (the sanitizer build replays them too).
TEST(OctreeBytes, TheFuzzCorpusLoadsAndItsRegressionsFailCleanly) {
  const char* source = std::getenv("DRONUMENT_SOURCE_DIR");
  ASSERT_NE(source, nullptr) << "ctest sets DRONUMENT_SOURCE_DIR";
  const fs::path fuzz = fs::path(source) / "fuzz";
  int seeds = 0, kept = 0;
  for (const std::string format : {"bt", "ot"}) {
    for (const auto& entry : fs::directory_iterator(fuzz / "corpus" / format)) {
      EXPECT_NO_THROW(read_octree_bytes(read_bytes(entry.path()), format == "bt", entry.path()))
          << entry.path();
      ++seeds;
    }
    const fs::path regressions = fuzz / "regressions" / format;
    if (!fs::exists(regressions)) continue;
    for (const auto& entry : fs::directory_iterator(regressions)) {
      try {
        read_octree_bytes(read_bytes(entry.path()), format == "bt", entry.path());
      } catch (const std::runtime_error&) {
      } catch (const std::invalid_argument&) {
      }
      ++kept;
    }
  }
  EXPECT_GE(seeds, 2);
  EXPECT_GE(kept, 4);
}
