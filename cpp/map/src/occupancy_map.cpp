// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/occupancy_map.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "dronument/core/check.hpp"
#include "dronument/core/ray_batch.hpp"
#include "dronument/map/octree_file.hpp"

namespace dronument {
namespace {

octomap::point3d to_octomap(const Vec3& p) {
  return {float(p.x()), float(p.y()), float(p.z())};
}
Vec3 to_eigen(const octomap::point3d& p) {
  return {p.x(), p.y(), p.z()};
}

// Throws unless `p_map` is representable in the octree's key range.
void require_in_key_range(const octomap::OcTree& tree, const PointsRef& p_map,
                          const std::string& name) {
  require_finite(p_map, name);
  octomap::OcTreeKey key;
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    if (!tree.coordToKeyChecked(p_map(i, 0), p_map(i, 1), p_map(i, 2), key)) {
      throw std::invalid_argument(name + " row " + std::to_string(i) +
                                  " lies outside the octree's addressable volume");
    }
  }
}

Aabb leaf_bounds(const octomap::OcTree& tree, bool occupied_only) {
  Aabb box = Aabb::inverted();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (occupied_only && !tree.isNodeOccupied(*it)) continue;
    const Vec3 c = to_eigen(it.getCoordinate());
    const double half = 0.5 * it.getSize();
    box.extend(c - Vec3::Constant(half));
    box.extend(c + Vec3::Constant(half));
  }
  return box;
}

// Counts of occupied and free voxels in any box of a VoxelGrid in O(1) (summed-volume tables).
class GridCounts {
 public:
  explicit GridCounts(const VoxelGrid& g) : n_(g.dims()), occupied_(size(), 0), free_(size(), 0) {
    const auto& s = g.states();
    for (int z = 0; z < n_.z(); ++z)
      for (int y = 0; y < n_.y(); ++y)
        for (int x = 0; x < n_.x(); ++x) {
          const uint8_t v = s[g.index(x, y, z)];
          accumulate(occupied_, x, y, z, v == static_cast<uint8_t>(CellState::kOccupied));
          accumulate(free_, x, y, z, v == static_cast<uint8_t>(CellState::kFree));
        }
  }
  /// Occupied and free voxels in cells [lo, hi) (clipped to the grid).
  std::pair<int64_t, int64_t> count(Vec3i lo, Vec3i hi) const {
    lo = lo.cwiseMax(0);
    hi = hi.cwiseMin(n_);
    if ((hi.array() <= lo.array()).any()) return {0, 0};
    return {box(occupied_, lo, hi), box(free_, lo, hi)};
  }

 private:
  size_t size() const { return size_t(n_.x() + 1) * (n_.y() + 1) * (n_.z() + 1); }
  size_t at(int x, int y, int z) const { return (size_t(z) * (n_.y() + 1) + y) * (n_.x() + 1) + x; }
  void accumulate(std::vector<int32_t>& t, int x, int y, int z, int32_t v) {
    t[at(x + 1, y + 1, z + 1)] = v + t[at(x, y + 1, z + 1)] + t[at(x + 1, y, z + 1)] +
                                 t[at(x + 1, y + 1, z)] - t[at(x, y, z + 1)] - t[at(x, y + 1, z)] -
                                 t[at(x + 1, y, z)] + t[at(x, y, z)];
  }
  int64_t box(const std::vector<int32_t>& t, const Vec3i& lo, const Vec3i& hi) const {
    return int64_t(t[at(hi.x(), hi.y(), hi.z())]) - t[at(lo.x(), hi.y(), hi.z())] -
           t[at(hi.x(), lo.y(), hi.z())] - t[at(hi.x(), hi.y(), lo.z())] +
           t[at(lo.x(), lo.y(), hi.z())] + t[at(lo.x(), hi.y(), lo.z())] +
           t[at(hi.x(), lo.y(), lo.z())] - t[at(lo.x(), lo.y(), lo.z())];
  }
  Vec3i n_;
  std::vector<int32_t> occupied_, free_;
};

// An OcTree that can be filled top-down from a dense grid (it needs the protected root).
class GridTree : public octomap::OcTree {
 public:
  explicit GridTree(double resolution) : OcTree(resolution) {}

  void fill(const VoxelGrid& grid) {
    const GridCounts counts(grid);
    clear();
    root = new octomap::OcTreeNode();
    fill_node(root, 0, Vec3i::Zero(), grid, counts);
    root->setLogOdds(root->getMaxChildLogOdds());
    tree_size = calcNumNodes();
    size_changed = true;
  }

 private:
  // `node` at `depth` covers keys [key0, key0 + 2^(16 - depth)) per axis.
  void fill_node(octomap::OcTreeNode* node, unsigned depth, const Vec3i& key0,
                 const VoxelGrid& grid, const GridCounts& counts) {
    const int half = 1 << (tree_depth - depth - 1);
    const int64_t volume = int64_t(half) * half * half;
    for (unsigned i = 0; i < 8; ++i) {
      const Vec3i child0 = key0 + Vec3i(i & 1, (i >> 1) & 1, (i >> 2) & 1) * half;
      const Vec3i lo = child0 - grid.first_key();
      const auto [occupied, free] = counts.count(lo, lo + Vec3i::Constant(half));
      if (occupied == 0 && free == 0) continue;  // unknown: no node
      octomap::OcTreeNode* child = createNodeChild(node, i);
      if (occupied == volume || free == volume) {
        child->setLogOdds(occupied == volume ? clamping_thres_max : clamping_thres_min);
        continue;
      }
      fill_node(child, depth + 1, child0, grid, counts);
      child->setLogOdds(child->getMaxChildLogOdds());
    }
  }
};

}  // namespace

OccupancyMap OccupancyMap::from_grid(const VoxelGrid& grid) {
  auto tree = std::make_unique<GridTree>(grid.resolution_m());
  tree->fill(grid);
  return OccupancyMap(std::unique_ptr<octomap::OcTree>(std::move(tree)));
}

OccupancyMap::OccupancyMap(double resolution_m) : cache_mutex_(std::make_unique<std::mutex>()) {
  require_positive(resolution_m, "resolution_m");
  tree_ = std::make_unique<octomap::OcTree>(resolution_m);
}

OccupancyMap::OccupancyMap(std::unique_ptr<octomap::OcTree> tree)
    : tree_(std::move(tree)), cache_mutex_(std::make_unique<std::mutex>()) {
  if (!tree_) throw std::invalid_argument("OccupancyMap needs a tree, got null");
}

OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;
OccupancyMap::~OccupancyMap() = default;

OccupancyMap OccupancyMap::load(const std::string& path) {
  return OccupancyMap(read_octree_file(path));
}

void OccupancyMap::save(const std::string& path) const {
  write_octree_file(*tree_, path);
}

void OccupancyMap::invalidate() {
  std::lock_guard<std::mutex> lock(*cache_mutex_);
  grid_.reset();
  field_.reset();
  caster_.reset();
  known_box_.reset();
}

const Aabb& OccupancyMap::known_box() const {
  std::lock_guard<std::mutex> lock(*cache_mutex_);
  if (!known_box_) known_box_ = std::make_shared<const Aabb>(leaf_bounds(*tree_, false));
  return *known_box_;
}

void OccupancyMap::insert_occupied(const PointsRef& p_map) {
  require_in_key_range(*tree_, p_map, "p_map");
  invalidate();
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    tree_->updateNode(p_map(i, 0), p_map(i, 1), p_map(i, 2), true, /*lazy_eval=*/true);
  }
  tree_->updateInnerOccupancy();
  tree_->prune();
}

void OccupancyMap::insert_free(const PointsRef& p_map) {
  require_in_key_range(*tree_, p_map, "p_map");
  invalidate();
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    tree_->updateNode(p_map(i, 0), p_map(i, 1), p_map(i, 2), false, /*lazy_eval=*/true);
  }
  tree_->updateInnerOccupancy();
  tree_->prune();
}

void OccupancyMap::insert_scan(const Vec3& origin_m, const PointsRef& p_map, double max_range_m) {
  require_finite(origin_m.transpose(), "origin_m");
  require_in_key_range(*tree_, p_map, "p_map");
  require_positive(max_range_m, "max_range_m");
  invalidate();
  octomap::Pointcloud cloud;
  cloud.reserve(p_map.rows());
  for (Eigen::Index i = 0; i < p_map.rows(); ++i)
    cloud.push_back(to_octomap(p_map.row(i).transpose()));
  tree_->insertPointCloud(cloud, to_octomap(origin_m), max_range_m, /*lazy_eval=*/true,
                          /*discretize=*/true);
  tree_->updateInnerOccupancy();
  tree_->prune();
}

Aabb OccupancyMap::bounds() const {
  return leaf_bounds(*tree_, false);
}
Aabb OccupancyMap::occupied_bounds() const {
  return leaf_bounds(*tree_, true);
}

size_t OccupancyMap::num_occupied_leaves() const {
  size_t n = 0;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it)
    n += tree_->isNodeOccupied(*it);
  return n;
}

Points OccupancyMap::occupied_voxel_centers() const {
  std::vector<Vec3> centers;
  const double res = resolution_m();
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const int edge = static_cast<int>(std::lround(it.getSize() / res));
    const Vec3 corner = to_eigen(it.getCoordinate()) - Vec3::Constant(0.5 * it.getSize());
    for (int k = 0; k < edge; ++k)
      for (int j = 0; j < edge; ++j)
        for (int i = 0; i < edge; ++i)
          centers.push_back(corner + (Vec3(i, j, k).array() + 0.5).matrix() * res);
  }
  Points out(centers.size(), 3);
  for (size_t i = 0; i < centers.size(); ++i) out.row(i) = centers[i].transpose();
  return out;
}

OccupancyVector OccupancyMap::occupancy(const PointsRef& p_map) const {
  require_finite(p_map, "p_map");
  OccupancyVector out(p_map.rows());
  octomap::OcTreeKey key;
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    out[i] = -1;
    if (!tree_->coordToKeyChecked(p_map(i, 0), p_map(i, 1), p_map(i, 2), key)) continue;
    const octomap::OcTreeNode* node = tree_->search(key);
    if (node != nullptr) out[i] = tree_->isNodeOccupied(node) ? 1 : 0;
  }
  return out;
}

RayHits OccupancyMap::cast_rays_octomap(const PointsRef& origins_m, const PointsRef& directions,
                                        double max_range_m) const {
  require_in_key_range(*tree_, origins_m, "origins_m");
  // castRay walks unknown space voxel by voxel up to the range asked for: no ray finds anything
  // beyond the farthest corner of the known leaves, so it is not walked further.
  const Aabb& box = known_box();
  return cast_batch(origins_m, directions, max_range_m,
                    [&](const Vec3& o, const Vec3& d, Vec3& hit) {
                      if (box.empty()) return std::numeric_limits<double>::infinity();
                      const Vec3 far = (o - box.min).cwiseAbs().cwiseMax((o - box.max).cwiseAbs());
                      const double range = std::min(max_range_m, far.norm() + resolution_m());
                      octomap::point3d end;
                      if (!tree_->castRay(to_octomap(o), to_octomap(d), end,
                                          /*ignoreUnknownCells=*/true, range)) {
                        return std::numeric_limits<double>::infinity();
                      }
                      hit = to_eigen(end);
                      return (hit - o).norm();
                    });
}

RayHits OccupancyMap::cast_rays(const PointsRef& origins_m, const PointsRef& directions,
                                double max_range_m) const {
  return ray_caster().cast_rays(origins_m, directions, max_range_m);
}

const VoxelGrid& OccupancyMap::grid() const {
  std::lock_guard<std::mutex> lock(*cache_mutex_);
  if (!grid_) grid_ = std::make_shared<const VoxelGrid>(*tree_);
  return *grid_;
}

const DistanceField& OccupancyMap::distance_field() const {
  const VoxelGrid& g = grid();
  std::lock_guard<std::mutex> lock(*cache_mutex_);
  if (!field_) field_ = std::make_shared<const DistanceField>(g);
  return *field_;
}

const RayCaster& OccupancyMap::ray_caster() const {
  const VoxelGrid& g = grid();
  std::lock_guard<std::mutex> lock(*cache_mutex_);
  if (!caster_) caster_ = std::make_shared<const RayCaster>(g);
  return *caster_;
}

}  // namespace dronument
