#include "air_hloc/map/builder.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "air_hloc/util/parallel.h"

namespace air_hloc {

void MapBuilderOptions::Check() const {
  sift.Check();
  vlad.Check();
  matcher.Check();
  triangulation.Check();
  if (!(min_depth > 0 && max_depth > min_depth))
    throw std::invalid_argument("MapBuilderOptions: need 0 < min_depth < max_depth");
  if (!(max_depth_discontinuity > 0))
    throw std::invalid_argument("MapBuilderOptions: max_depth_discontinuity must be > 0");
  if (!(merge_distance > 0))
    throw std::invalid_argument("MapBuilderOptions: merge_distance must be > 0");
  if (pairs_per_image < 0)
    throw std::invalid_argument("MapBuilderOptions: pairs_per_image must be >= 0");
  if (!(max_epipolar_error > 0))
    throw std::invalid_argument("MapBuilderOptions: max_epipolar_error must be > 0");
  if (num_threads < 0) throw std::invalid_argument("MapBuilderOptions: num_threads must be >= 0");
  dnn.Check();
  if (local_onnx_kind != "onnx_dense" && local_onnx_kind != "onnx_sparse")
    throw std::invalid_argument(
        "MapBuilderOptions: local_onnx_kind must be onnx_dense or onnx_sparse");
  if (!local_onnx.model.empty() && sift.descriptor_precision == DescriptorPrecision::kUint8)
    throw std::invalid_argument(
        "MapBuilderOptions: uint8 descriptor storage holds RootSIFT only; use float16 or "
        "float32 with an ONNX extractor");
}

namespace {

// The backends the options ask for, and their query-side objects.
bool MakeBuilderBackends(const MapBuilderOptions& options, MapBackends* backends,
                         std::unique_ptr<LocalFeatureExtractor>* extractor,
                         std::unique_ptr<GlobalDescriptor>* global, std::string* error) {
  BackendOptions runtime;
  runtime.local_model = options.local_onnx.model;
  runtime.global_model = options.global_onnx.model;
  runtime.dnn = options.dnn;
  if (!options.local_onnx.model.empty() &&
      !DescribeOnnxBackend(options.local_onnx_kind, options.local_onnx, &backends->local, error)) {
    return false;
  }
  if (!MakeLocalExtractor(backends->local, options.sift, runtime, extractor, error)) return false;
  if (options.global_onnx.model.empty()) return true;
  return DescribeOnnxBackend("onnx", options.global_onnx, &backends->global, error) &&
         MakeGlobalDescriptor(backends->global, options.global_onnx.name, VladModel(), runtime,
                              global, error);
}

}  // namespace

namespace {

// Union-find over all keypoints of all images, for tracks.
class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  size_t Find(size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<size_t> parent_;
};

// Depth of keypoint (x, y) from a (possibly lower-resolution) depth map, or <= 0 when the
// depth is missing, out of range, or at a depth edge (where the lookup is unreliable).
double LookupDepth(const MapBuilderOptions& options, const cv::Mat& depth, double sx, double sy,
                   double x, double y) {
  const int u = static_cast<int>(std::lround(x / sx));
  const int v = static_cast<int>(std::lround(y / sy));
  if (u < 1 || v < 1 || u >= depth.cols - 1 || v >= depth.rows - 1) return -1;
  const double d = depth.at<uint16_t>(v, u) * 1e-3;
  if (d < options.min_depth || d > options.max_depth) return -1;
  for (int dv = -1; dv <= 1; ++dv) {
    for (int du = -1; du <= 1; ++du) {
      const double n = depth.at<uint16_t>(v + dv, u + du) * 1e-3;
      if (std::abs(n - d) > options.max_depth_discontinuity * d) return -1;
    }
  }
  return d;
}

struct ImagePair {
  int a;
  int b;
};

// Covisible pairs from the known poses: nearby centres, similar viewing directions.
std::vector<ImagePair> SelectPairs(const std::vector<Rigid3d>& poses, int pairs_per_image) {
  const int n = static_cast<int>(poses.size());
  std::vector<Eigen::Vector3d> centres(n), dirs(n);
  for (int i = 0; i < n; ++i) {
    centres[i] = ProjectionCenter(poses[i]);
    dirs[i] = OpticalAxis(poses[i]);
  }
  std::vector<ImagePair> pairs;
  std::vector<std::pair<double, int>> scored;
  for (int i = 0; i < n; ++i) {
    scored.clear();
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const double cos_angle = dirs[i].dot(dirs[j]);
      if (cos_angle < std::cos(60.0 * M_PI / 180.0)) continue;
      // One radian of rotation weighs like two metres of translation.
      const double score =
          (centres[i] - centres[j]).norm() + 2.0 * std::acos(std::min(1.0, cos_angle));
      scored.emplace_back(score, j);
    }
    const int keep = std::min<int>(pairs_per_image, scored.size());
    std::partial_sort(scored.begin(), scored.begin() + keep, scored.end());
    for (int t = 0; t < keep; ++t) {
      const int j = scored[t].second;
      pairs.push_back({std::min(i, j), std::max(i, j)});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const ImagePair& x, const ImagePair& y) {
    return std::tie(x.a, x.b) < std::tie(y.a, y.b);
  });
  pairs.erase(
      std::unique(pairs.begin(), pairs.end(),
                  [](const ImagePair& x, const ImagePair& y) { return x.a == y.a && x.b == y.b; }),
      pairs.end());
  return pairs;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

}  // namespace

bool ExtractImageFeatures(const LocalFeatureExtractor& extractor, const std::string& image_path,
                          const Camera& camera, DescriptorPrecision precision,
                          LocalFeatures* features, std::string* error,
                          const GlobalDescriptor* global, Eigen::VectorXf* global_out) {
  const cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
  if (image.empty()) {
    *error = "cannot read image " + image_path;
    return false;
  }
  if (image.cols != camera.width || image.rows != camera.height) {
    *error = "image " + image_path + " is " + std::to_string(image.cols) + "x" +
             std::to_string(image.rows) + ", the camera says " + std::to_string(camera.width) +
             "x" + std::to_string(camera.height);
    return false;
  }
  if (!extractor.Extract(image, features, error)) return false;
  QuantizeDescriptors(precision, &features->descriptors);
  return global == nullptr || global->Compute(image, *features, global_out, error);
}

bool BuildVladDatabase(const VladOptions& options, int num_threads, Map* map, std::string* error) {
  const int n = map->NumImages();
  std::vector<const DescriptorMatrix*> all;
  for (const MapImage& im : map->images) all.push_back(&im.features.descriptors);
  if (!TrainVlad(options, all, &map->vlad, error)) return false;
  map->global_descriptors.resize(n, map->vlad.OutputDim());
  ParallelFor(n, num_threads, [&](int i) {
    map->global_descriptors.row(i) =
        EncodeVlad(map->vlad, map->images[i].features.descriptors).transpose();
  });
  map->global_model = "vlad";
  return true;
}

namespace {

// Keypoints lifted to 3D (world) by their depth, per image and keypoint.
struct LiftedKeypoints {
  std::vector<std::vector<Eigen::Vector3d>> xyz;
  std::vector<std::vector<char>> has;
};

// Tracks over all keypoints of all images, a keypoint named by its global index
// offset[image] + keypoint.
struct Tracks {
  std::vector<size_t> offset;              // NumImages() + 1
  std::vector<int> image_of;               // global index -> image
  std::vector<std::vector<size_t>> lists;  // global indices of each track
};

bool CheckBuildInputs(const MapBuilderOptions& options, const PosedImageSet& images,
                      std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  if (images.images.empty()) {
    *error = "no mapping images in " + images.root;
    return false;
  }
  for (const PosedImage& im : images.images) {
    if (!im.has_pose) {
      *error = "mapping image " + im.name + " has no pose";
      return false;
    }
    if (im.camera_id < 0 || im.camera_id >= static_cast<int>(images.cameras.size())) {
      *error = "mapping image " + im.name + " has an unknown camera";
      return false;
    }
  }
  return true;
}

// Lifts an image's keypoints with its 16-bit depth map (millimetres).
bool LiftKeypoints(const MapBuilderOptions& options, const PosedImage& src, const Camera& camera,
                   const LocalFeatures& features, std::vector<Eigen::Vector3d>* lifted,
                   std::vector<char>* has_lifted, std::string* error) {
  const cv::Mat depth = cv::imread(src.depth_path, cv::IMREAD_ANYDEPTH);
  if (depth.empty() || depth.type() != CV_16UC1) {
    *error = "cannot read 16-bit depth " + src.depth_path;
    return false;
  }
  const double sx = static_cast<double>(camera.width) / depth.cols;
  const double sy = static_cast<double>(camera.height) / depth.rows;
  const Rigid3d world_from_cam = src.cam_from_world.Inverse();
  for (int k = 0; k < features.size(); ++k) {
    const double x = features.keypoints(k, 0), y = features.keypoints(k, 1);
    const double d = LookupDepth(options, depth, sx, sy, x, y);
    if (d <= 0) continue;
    const Eigen::Vector2d nrm = camera.ImageToNormalized(Eigen::Vector2d(x, y));
    (*lifted)[k] = world_from_cam * Eigen::Vector3d(nrm.x() * d, nrm.y() * d, d);
    (*has_lifted)[k] = 1;
  }
  return true;
}

// Stage 1: local features (and a learned global descriptor) and depth lifting, in parallel
// over images.
bool ExtractAndLift(const MapBuilderOptions& options, const PosedImageSet& images,
                    const LocalFeatureExtractor& extractor, const GlobalDescriptor* global,
                    Map* map, LiftedKeypoints* lifted, std::string* error,
                    const ProgressCallback& progress) {
  const int n = static_cast<int>(images.images.size());
  lifted->xyz.assign(n, {});
  lifted->has.assign(n, {});
  std::mutex mutex;
  std::string first_error;
  int done = 0;
  ParallelFor(n, options.num_threads, [&](int i) {
    const PosedImage& src = images.images[i];
    MapImage& dst = map->images[i];
    dst.name = src.name;
    dst.camera_id = src.camera_id;
    dst.cam_from_world = src.cam_from_world;
    std::string err;
    const Camera& camera = images.cameras[src.camera_id];
    Eigen::VectorXf global_row;
    bool ok =
        ExtractImageFeatures(extractor, src.image_path, camera, options.sift.descriptor_precision,
                             &dst.features, &err, global, &global_row);
    if (ok && global) map->global_descriptors.row(i) = global_row.transpose();
    if (ok) {
      const int m = dst.features.size();
      dst.point3d_ids.assign(m, kNoPoint3D);
      lifted->xyz[i].assign(m, Eigen::Vector3d::Zero());
      lifted->has[i].assign(m, 0);
      if (options.use_depth && !src.depth_path.empty()) {
        ok = LiftKeypoints(options, src, camera, dst.features, &lifted->xyz[i], &lifted->has[i],
                           &err);
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    if (!ok && first_error.empty()) first_error = err;
    ++done;
    if (progress) progress(done, n, "features");
  });
  if (!first_error.empty()) {
    *error = first_error;
    return false;
  }
  return true;
}

// The matches of a covisible pair that agree with the known poses: near their epipolar
// lines (Sampson distance, the cheap equivalent of COLMAP's two-view verification) and,
// with depth on both sides, with lifted points that agree.
std::vector<std::pair<int, int>> VerifiedMatches(const MapBuilderOptions& options, const Map& map,
                                                 const LiftedKeypoints& lifted,
                                                 const ImagePair& pair) {
  const int a = pair.a, b = pair.b;
  const MapImage& ia = map.images[a];
  const MapImage& ib = map.images[b];
  std::vector<FeatureMatch> matches;
  MatchDescriptors(options.matcher, ia.features.descriptors, ib.features.descriptors, &matches);
  const Camera& ca = map.cameras[ia.camera_id];
  const Camera& cb = map.cameras[ib.camera_id];
  const Rigid3d b_from_a = ib.cam_from_world * ia.cam_from_world.Inverse();
  const Eigen::Matrix3d E = Skew(b_from_a.translation) * b_from_a.rotation.toRotationMatrix();
  const double focal = 0.5 * (ca.FocalX() + cb.FocalX());
  const double thr = options.max_epipolar_error / focal;
  std::vector<std::pair<int, int>> kept;
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector2d pa = ca.ImageToNormalized(Eigen::Vector2d(
        ia.features.keypoints(m.query_idx, 0), ia.features.keypoints(m.query_idx, 1)));
    const Eigen::Vector2d pb = cb.ImageToNormalized(
        Eigen::Vector2d(ib.features.keypoints(m.db_idx, 0), ib.features.keypoints(m.db_idx, 1)));
    const Eigen::Vector3d xa = pa.homogeneous(), xb = pb.homogeneous();
    const Eigen::Vector3d Exa = E * xa, Etxb = E.transpose() * xb;
    const double num = xb.dot(Exa);
    const double den = Exa.head<2>().squaredNorm() + Etxb.head<2>().squaredNorm();
    if (den <= 0 || num * num / den > thr * thr) continue;
    if (lifted.has[a][m.query_idx] && lifted.has[b][m.db_idx]) {
      const Eigen::Vector3d& Xa = lifted.xyz[a][m.query_idx];
      const Eigen::Vector3d& Xb = lifted.xyz[b][m.db_idx];
      const double depth = (Xa - ProjectionCenter(ia.cam_from_world)).norm();
      if ((Xa - Xb).norm() > std::max(options.merge_distance, 0.02 * depth)) continue;
    }
    kept.emplace_back(m.query_idx, m.db_idx);
  }
  return kept;
}

// Stage 3: tracks from geometrically verified matches between covisible pairs. Every
// keypoint is in one track; only tracks with a match or a lifted point matter.
Tracks MatchTracks(const MapBuilderOptions& options, const Map& map, const LiftedKeypoints& lifted,
                   const ProgressCallback& progress) {
  const int n = map.NumImages();
  std::vector<Rigid3d> poses(n);
  for (int i = 0; i < n; ++i) poses[i] = map.images[i].cam_from_world;
  const std::vector<ImagePair> pairs = SelectPairs(poses, options.pairs_per_image);
  Tracks tracks;
  tracks.offset.assign(n + 1, 0);
  for (int i = 0; i < n; ++i)
    tracks.offset[i + 1] = tracks.offset[i] + map.images[i].features.size();
  const std::vector<size_t>& offset = tracks.offset;
  std::vector<std::vector<std::pair<int, int>>> pair_matches(pairs.size());
  std::mutex mutex;
  int done = 0;
  ParallelFor(static_cast<int>(pairs.size()), options.num_threads, [&](int p) {
    pair_matches[p] = VerifiedMatches(options, map, lifted, pairs[p]);
    std::lock_guard<std::mutex> lock(mutex);
    ++done;
    if (progress && (done % 16 == 0 || done == static_cast<int>(pairs.size())))
      progress(done, static_cast<int>(pairs.size()), "matching");
  });
  UnionFind uf(offset[n]);
  for (size_t p = 0; p < pairs.size(); ++p) {
    for (const auto& m : pair_matches[p]) {
      uf.Union(offset[pairs[p].a] + m.first, offset[pairs[p].b] + m.second);
    }
  }
  // Group observations by track root.
  tracks.image_of.resize(offset[n]);
  for (int i = 0; i < n; ++i)
    for (size_t g = offset[i]; g < offset[i + 1]; ++g) tracks.image_of[g] = i;
  std::vector<int64_t> track_of_root(offset[n], -1);
  for (size_t g = 0; g < offset[n]; ++g) {
    const size_t root = uf.Find(g);
    if (track_of_root[root] < 0) {
      track_of_root[root] = static_cast<int64_t>(tracks.lists.size());
      tracks.lists.emplace_back();
    }
    tracks.lists[track_of_root[root]].push_back(g);
  }
  return tracks;
}

// A track's 3D point from depth where available (robust mean of the lifted observations:
// a per-axis median start, then the mean of the lifts close to it), else triangulated when
// long enough. *from_depth: whether it came from depth.
bool TrackPoint(const MapBuilderOptions& options, const Map& map, const LiftedKeypoints& lifted,
                const Tracks& tracks, const std::vector<size_t>& track, Eigen::Vector3d* xyz,
                bool* from_depth) {
  std::vector<Eigen::Vector3d> lifts;
  for (size_t g : track) {
    const int i = tracks.image_of[g];
    const int k = static_cast<int>(g - tracks.offset[i]);
    if (lifted.has[i][k]) lifts.push_back(lifted.xyz[i][k]);
  }
  *from_depth = !lifts.empty();
  if (!lifts.empty()) {
    Eigen::Vector3d median;
    for (int c = 0; c < 3; ++c) {
      std::vector<double> v;
      for (const auto& l : lifts) v.push_back(l[c]);
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      median[c] = v[v.size() / 2];
    }
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (const auto& l : lifts) {
      if ((l - median).norm() <= options.merge_distance + 0.02 * median.norm()) {
        sum += l;
        ++count;
      }
    }
    *xyz = count > 0 ? Eigen::Vector3d(sum / count) : median;
    return true;
  }
  if (static_cast<int>(track.size()) < options.triangulation.min_track_length) return false;
  std::vector<TrackObservation> obs;
  for (size_t g : track) {
    const int i = tracks.image_of[g];
    const int k = static_cast<int>(g - tracks.offset[i]);
    const MapImage& im = map.images[i];
    obs.push_back({&map.cameras[im.camera_id], im.cam_from_world,
                   Eigen::Vector2d(im.features.keypoints(k, 0), im.features.keypoints(k, 1))});
  }
  TriangulationResult tri;
  if (!TriangulateTrack(options.triangulation, obs, &tri)) return false;
  *xyz = tri.xyz;
  return true;
}

// Per image, the track's observation that reprojects best onto xyz, if within the
// threshold: (image, (squared error, global index)).
std::vector<std::pair<int, std::pair<double, size_t>>> BestObservations(
    const MapBuilderOptions& options, const Map& map, const Tracks& tracks,
    const std::vector<size_t>& track, const Eigen::Vector3d& xyz) {
  const double max_err2 =
      options.triangulation.max_reprojection_error * options.triangulation.max_reprojection_error;
  std::vector<std::pair<int, std::pair<double, size_t>>> best;
  for (size_t g : track) {
    const int i = tracks.image_of[g];
    const int k = static_cast<int>(g - tracks.offset[i]);
    const MapImage& im = map.images[i];
    const Eigen::Vector3d pc = im.cam_from_world * xyz;
    if (pc.z() <= 0) continue;
    const Eigen::Vector2d px = map.cameras[im.camera_id].NormalizedToImage(pc.hnormalized());
    const double e2 =
        (px - Eigen::Vector2d(im.features.keypoints(k, 0), im.features.keypoints(k, 1)))
            .squaredNorm();
    if (e2 > max_err2) continue;
    auto it = std::find_if(best.begin(), best.end(), [i](const auto& b) { return b.first == i; });
    if (it == best.end()) {
      best.push_back({i, {e2, g}});
    } else if (e2 < it->second.first) {
      it->second = {e2, g};
    }
  }
  return best;
}

// Stage 4: one 3D point per track, its observations kept by reprojection error, added to
// the map with the ids of the keypoints that observe it.
bool MakePoints(const MapBuilderOptions& options, const LiftedKeypoints& lifted,
                const Tracks& tracks, Map* map, std::string* error) {
  const size_t num_tracks = tracks.lists.size();
  std::vector<MapPoint> points(num_tracks);
  std::vector<char> point_ok(num_tracks, 0);
  std::vector<std::vector<size_t>> point_obs(num_tracks);
  ParallelFor(static_cast<int>(num_tracks), options.num_threads, [&](int t) {
    const std::vector<size_t>& track = tracks.lists[t];
    Eigen::Vector3d xyz;
    bool from_depth = false;
    if (!TrackPoint(options, *map, lifted, tracks, track, &xyz, &from_depth)) return;
    const auto best = BestObservations(options, *map, tracks, track, xyz);
    if (best.empty()) return;
    if (!from_depth && static_cast<int>(best.size()) < options.triangulation.min_track_length)
      return;
    double err = 0;
    for (const auto& b : best) {
      point_obs[t].push_back(b.second.second);
      err += std::sqrt(b.second.first);
    }
    points[t].xyz = xyz;
    points[t].error = static_cast<float>(err / best.size());
    points[t].track_length = static_cast<int32_t>(best.size());
    point_ok[t] = 1;
  });
  for (size_t t = 0; t < num_tracks; ++t) {
    if (!point_ok[t]) continue;
    const int64_t id = static_cast<int64_t>(map->points3d.size());
    map->points3d.push_back(points[t]);
    for (size_t g : point_obs[t]) {
      const int i = tracks.image_of[g];
      map->images[i].point3d_ids[g - tracks.offset[i]] = id;
    }
  }
  if (map->points3d.empty()) {
    *error = "no 3D points could be made: no depth and no triangulable matches";
    return false;
  }
  return true;
}

}  // namespace

bool BuildMap(const MapBuilderOptions& options, const PosedImageSet& images, Map* map,
              std::string* error, const ProgressCallback& progress) {
  if (!CheckBuildInputs(options, images, error)) return false;
  const int n = static_cast<int>(images.images.size());
  // Images and pairs are processed in parallel on our own threads (see Localiser).
  SetMatcherBlasThreads(1);
  *map = Map();
  map->cameras = images.cameras;
  map->sift = options.sift;
  map->images.resize(n);

  std::unique_ptr<LocalFeatureExtractor> extractor;
  std::unique_ptr<GlobalDescriptor> global;
  if (!MakeBuilderBackends(options, &map->backends, &extractor, &global, error)) return false;
  if (global) map->global_descriptors.resize(n, global->Dim());

  LiftedKeypoints lifted;
  if (!ExtractAndLift(options, images, *extractor, global.get(), map, &lifted, error, progress)) {
    return false;
  }

  // 2. Retrieval database: the learned global descriptors, or a VLAD codebook learned from
  // the mapping images.
  if (global) {
    map->global_model = options.global_onnx.name.empty() ? "onnx" : options.global_onnx.name;
  } else {
    if (progress) progress(0, 1, "vlad");
    if (!BuildVladDatabase(options.vlad, options.num_threads, map, error)) return false;
    if (progress) progress(1, 1, "vlad");
  }

  const Tracks tracks = MatchTracks(options, *map, lifted, progress);
  if (!MakePoints(options, lifted, tracks, map, error)) return false;
  if (progress) progress(1, 1, "points");
  return map->Validate(error);
}

}  // namespace air_hloc
