#include "air_hloc/io/colmap_map.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <unordered_map>

#include "air_hloc/io/hloc_features.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/parallel.h"

namespace air_hloc {
namespace {

// COLMAP's image origin is half a pixel away from air_hloc's.
constexpr double kColmapPixelOffset = 0.5;

// Index of cx in the model's parameters (cy follows): models with one focal length put
// it at 1, the others at 2.
int PrincipalIndex(CameraModel model) {
  return model == CameraModel::kSimplePinhole || model == CameraModel::kSimpleRadial ||
                 model == CameraModel::kRadial
             ? 1
             : 2;
}

Camera ShiftPrincipalPoint(const Camera& camera, double offset) {
  Camera out = camera;
  const int c = PrincipalIndex(camera.model);
  if (static_cast<int>(out.params.size()) > c + 1) {
    out.params[c] += offset;
    out.params[c + 1] += offset;
  }
  return out;
}

// One model image's observations: (3D point index in model order, point2D index).
struct Observation {
  int point;
  uint32_t point2d;
};

struct ImportState {
  std::vector<std::vector<Observation>> observations;  // per image
  std::vector<double> model_errors;                    // per model point
};

bool Fail(const std::string& what, std::string* error) {
  *error = what;
  return false;
}

// Cameras, images (name, camera, pose) and the per-image observations from the tracks.
bool ConvertStructure(const ColmapModel& model, Map* map, ImportState* state, std::string* error) {
  std::unordered_map<uint32_t, int> camera_index, image_index;
  for (const ColmapCamera& c : model.cameras) {
    camera_index[c.camera_id] = static_cast<int>(map->cameras.size());
    map->cameras.push_back(CameraFromColmap(c.camera));
  }
  map->images.resize(model.images.size());
  for (size_t i = 0; i < model.images.size(); ++i) {
    const ColmapImage& src = model.images[i];
    image_index[src.image_id] = static_cast<int>(i);
    map->images[i].name = src.name;
    map->images[i].camera_id = camera_index.at(src.camera_id);
    map->images[i].cam_from_world = src.cam_from_world;
  }
  state->observations.assign(model.images.size(), {});
  for (size_t p = 0; p < model.points3d.size(); ++p) {
    state->model_errors.push_back(model.points3d[p].error);
    for (const ColmapTrackElement& t : model.points3d[p].track) {
      state->observations[image_index.at(t.image_id)].push_back(
          {static_cast<int>(p), t.point2d_idx});
    }
  }
  if (model.images.empty()) return Fail("the COLMAP model has no images", error);
  if (model.points3d.empty()) return Fail("the COLMAP model has no 3D points", error);
  return true;
}

// hloc features: the model's point2D k is the file's keypoint k.
bool ReadHlocLocalFeatures(const ColmapImportOptions& options, const ColmapModel& model,
                           const ImportState& state, Map* map,
                           std::vector<std::vector<int>>* point_of_keypoint, std::string* error) {
  HlocFeatureFile file;
  if (!file.Open(options.features_path, error)) return false;
  int dim = -1;
  for (size_t i = 0; i < model.images.size(); ++i) {
    const ColmapImage& src = model.images[i];
    HlocLocalFeatures h;
    if (!file.ReadLocal(src.name, &h, error)) return false;
    const int n = static_cast<int>(h.keypoints.rows());
    if (!src.points2d.empty() && n != static_cast<int>(src.points2d.size())) {
      return Fail(options.features_path + ": image " + src.name + " has " + std::to_string(n) +
                      " keypoints, the COLMAP model " + std::to_string(src.points2d.size()) +
                      " points2D: the features are not the model's",
                  error);
    }
    if (dim >= 0 && h.descriptors.cols() != dim) {
      return Fail(options.features_path + ": image " + src.name + " has " +
                      std::to_string(h.descriptors.cols()) +
                      "-dimensional descriptors, earlier "
                      "images " +
                      std::to_string(dim),
                  error);
    }
    dim = static_cast<int>(h.descriptors.cols());
    if (!h.keypoints.allFinite() || !h.descriptors.allFinite())
      return Fail(options.features_path + ": image " + src.name + " has non-finite features",
                  error);
    LocalFeatures& f = map->images[i].features;
    f.keypoints = h.keypoints;
    f.scales = Eigen::VectorXf::Ones(n);  // hloc's files carry no keypoint size
    f.descriptors = h.descriptors;
    for (int k = 0; k < n; ++k) {
      const float norm = f.descriptors.row(k).norm();
      if (norm > 0) f.descriptors.row(k) /= norm;
    }
    QuantizeDescriptors(options.sift.descriptor_precision, &f.descriptors);
    std::vector<int>& points = (*point_of_keypoint)[i];
    points.assign(n, -1);
    for (const Observation& o : state.observations[i]) {
      if (static_cast<int>(o.point2d) >= n) {
        return Fail(options.features_path + ": image " + src.name + " has " + std::to_string(n) +
                        " keypoints, the model observes point2D " + std::to_string(o.point2d),
                    error);
      }
      const Eigen::Vector2d kp(h.keypoints(o.point2d, 0), h.keypoints(o.point2d, 1));
      const Eigen::Vector2d model_kp =
          src.points2d[o.point2d] - Eigen::Vector2d::Constant(kColmapPixelOffset);
      if ((kp - model_kp).norm() > options.max_keypoint_offset) {
        return Fail(options.features_path + ": image " + src.name + " keypoint " +
                        std::to_string(o.point2d) + " is " +
                        std::to_string((kp - model_kp).norm()) +
                        " px from the model's point2D: the features are not the model's",
                    error);
      }
      points[o.point2d] = o.point;
    }
  }
  return true;
}

// Built-in features: SIFT from the images; each observation takes the nearest keypoint to
// its 3D point's projection within the radius, closest pairs first, one point per keypoint.
bool ExtractAndAssociate(const ColmapImportOptions& options, const ColmapModel& model,
                         const ImportState& state, Map* map,
                         std::vector<std::vector<int>>* point_of_keypoint, std::string* error,
                         const ProgressCallback& progress) {
  const SiftExtractor extractor(options.sift);
  const int n = map->NumImages();
  std::vector<std::string> errors(n);
  std::mutex mutex;
  int done = 0;
  ParallelFor(n, options.num_threads, [&](int i) {
    MapImage& im = map->images[i];
    const std::string path = JoinPath(options.image_dir, im.name);
    if (!FileExists(path)) {
      errors[i] = "image " + im.name + " of the COLMAP model is not in " + options.image_dir;
      return;
    }
    const Camera& camera = map->cameras[im.camera_id];
    if (!ExtractImageFeatures(extractor, path, camera, options.sift.descriptor_precision,
                              &im.features, &errors[i])) {
      return;
    }
    const double r2 = options.association_radius * options.association_radius;
    std::vector<std::pair<double, std::pair<int, int>>> candidates;  // (d2, (keypoint, point))
    for (const Observation& o : state.observations[i]) {
      const Eigen::Vector3d pc = im.cam_from_world * model.points3d[o.point].xyz;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d px = camera.NormalizedToImage(pc.hnormalized());
      for (int k = 0; k < im.features.size(); ++k) {
        const double d2 =
            (px - im.features.keypoints.row(k).transpose().cast<double>()).squaredNorm();
        if (d2 <= r2) candidates.push_back({d2, {k, o.point}});
      }
    }
    std::sort(candidates.begin(), candidates.end());
    std::vector<int>& points = (*point_of_keypoint)[i];
    points.assign(im.features.size(), -1);
    std::unordered_map<int, int> taken;  // point -> keypoint in this image
    for (const auto& c : candidates) {
      const int k = c.second.first, p = c.second.second;
      if (points[k] >= 0 || taken.count(p)) continue;
      points[k] = p;
      taken[p] = k;
    }
    if (progress) {
      std::lock_guard<std::mutex> lock(mutex);
      progress(++done, n, "features");
    }
  });
  for (const std::string& e : errors) {
    if (!e.empty()) return Fail(e, error);
  }
  return true;
}

// Map 3D points: the model's points that kept an observation, renumbered; errors are the
// model's (hloc features) or the mean association distance (built-in features).
void MakePoints(const ColmapModel& model, const ImportState& state, bool model_errors,
                const std::vector<std::vector<int>>& point_of_keypoint, Map* map) {
  const int num_model_points = static_cast<int>(model.points3d.size());
  std::vector<int> count(num_model_points, 0);
  std::vector<double> error_sum(num_model_points, 0);
  for (int i = 0; i < map->NumImages(); ++i) {
    const MapImage& im = map->images[i];
    const Camera& camera = map->cameras[im.camera_id];
    for (int k = 0; k < static_cast<int>(point_of_keypoint[i].size()); ++k) {
      const int p = point_of_keypoint[i][k];
      if (p < 0) continue;
      ++count[p];
      const Eigen::Vector3d pc = im.cam_from_world * model.points3d[p].xyz;
      if (pc.z() > 0) {
        error_sum[p] += (camera.NormalizedToImage(pc.hnormalized()) -
                         im.features.keypoints.row(k).transpose().cast<double>())
                            .norm();
      }
    }
  }
  std::vector<int64_t> new_id(num_model_points, kNoPoint3D);
  for (int p = 0; p < num_model_points; ++p) {
    if (count[p] == 0) continue;
    new_id[p] = static_cast<int64_t>(map->points3d.size());
    MapPoint point;
    point.xyz = model.points3d[p].xyz;
    point.error =
        static_cast<float>(model_errors ? state.model_errors[p] : error_sum[p] / count[p]);
    point.track_length = count[p];
    map->points3d.push_back(point);
  }
  for (int i = 0; i < map->NumImages(); ++i) {
    std::vector<int64_t>& ids = map->images[i].point3d_ids;
    ids.assign(point_of_keypoint[i].size(), kNoPoint3D);
    for (size_t k = 0; k < ids.size(); ++k) {
      if (point_of_keypoint[i][k] >= 0) ids[k] = new_id[point_of_keypoint[i][k]];
    }
  }
}

bool ReadHlocGlobalFeatures(const ColmapImportOptions& options, Map* map, std::string* error) {
  HlocFeatureFile file;
  if (!file.Open(options.global_path, error)) return false;
  for (int i = 0; i < map->NumImages(); ++i) {
    Eigen::VectorXf g;
    if (!file.ReadGlobal(map->images[i].name, &g, error)) return false;
    if (i == 0) map->global_descriptors.resize(map->NumImages(), g.size());
    if (g.size() != map->global_descriptors.cols()) {
      return Fail(options.global_path + ": image " + map->images[i].name + " has a " +
                      std::to_string(g.size()) + "-dimensional global descriptor, earlier images " +
                      std::to_string(map->global_descriptors.cols()),
                  error);
    }
    const float norm = g.norm();
    if (!g.allFinite() || !(norm > 0)) {
      return Fail(options.global_path + ": image " + map->images[i].name +
                      " has a zero or non-finite global descriptor",
                  error);
    }
    map->global_descriptors.row(i) = g.transpose() / norm;
  }
  map->global_model = !options.global_name.empty() ? options.global_name
                      : !GlobalNameFromPath(options.global_path).empty()
                          ? GlobalNameFromPath(options.global_path)
                          : "global";
  return true;
}

}  // namespace

Camera CameraFromColmap(const Camera& colmap_camera) {
  return ShiftPrincipalPoint(colmap_camera, -kColmapPixelOffset);
}

Camera CameraToColmap(const Camera& camera) {
  return ShiftPrincipalPoint(camera, kColmapPixelOffset);
}

std::string HlocNameFromPath(const std::string& path, const std::string& prefix) {
  const size_t slash = path.find_last_of('/');
  const std::string base = path.substr(slash == std::string::npos ? 0 : slash + 1);
  const std::string suffix = ".h5";
  if (base.size() <= prefix.size() + suffix.size() || base.compare(0, prefix.size(), prefix) != 0 ||
      base.compare(base.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return "";
  }
  return base.substr(prefix.size(), base.size() - prefix.size() - suffix.size());
}

std::string GlobalNameFromPath(const std::string& path) {
  return HlocNameFromPath(path, "global-feats-");
}

bool MapToColmapModel(const Map& map, ColmapModel* model, std::string* error) {
  if (!map.Validate(error)) return false;
  ColmapModel out;
  for (size_t c = 0; c < map.cameras.size(); ++c) {
    if (ColmapModelId(map.cameras[c].model) < 0)
      return Fail("camera " + std::to_string(c) + " has a model COLMAP cannot store", error);
    out.cameras.push_back({static_cast<uint32_t>(c + 1), CameraToColmap(map.cameras[c])});
  }
  out.points3d.resize(map.points3d.size());
  for (size_t p = 0; p < map.points3d.size(); ++p) {
    out.points3d[p].point3d_id = static_cast<int64_t>(p + 1);
    out.points3d[p].xyz = map.points3d[p].xyz;
    out.points3d[p].error = map.points3d[p].error;
  }
  out.images.resize(map.images.size());
  for (int i = 0; i < map.NumImages(); ++i) {
    ColmapImage& im = out.images[i];
    im.image_id = static_cast<uint32_t>(i + 1);
    im.camera_id = static_cast<uint32_t>(map.images[i].camera_id + 1);
    im.name = map.images[i].name;
    im.cam_from_world = map.images[i].cam_from_world;
    const ImageFeatureView f = map.Features(i);
    for (int k = 0; k < f.size; ++k) {
      im.points2d.push_back(f.Keypoint(k) + Eigen::Vector2d::Constant(kColmapPixelOffset));
      const int64_t id = f.point3d_ids[k];
      im.point3d_ids.push_back(id == kNoPoint3D ? kColmapNoPoint3D : id + 1);
      if (id != kNoPoint3D)
        out.points3d[id].track.push_back({im.image_id, static_cast<uint32_t>(k)});
    }
  }
  *model = std::move(out);
  return true;
}

void ColmapImportOptions::Check() const {
  sift.Check();
  vlad.Check();
  if (features_path.empty() && image_dir.empty())
    throw std::invalid_argument(
        "COLMAP import: give the images (built-in features) or a features file");
  if (!(association_radius > 0))
    throw std::invalid_argument("COLMAP import: association_radius must be > 0");
  if (!(max_keypoint_offset >= 0))
    throw std::invalid_argument("COLMAP import: max_keypoint_offset must be >= 0");
  if (num_threads < 0) throw std::invalid_argument("COLMAP import: num_threads must be >= 0");
}

bool ImportColmapModel(const ColmapImportOptions& options, const ColmapModel& model, Map* map,
                       std::string* error, const ProgressCallback& progress) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    return Fail(e.what(), error);
  }
  std::string what;
  if (!model.Validate(&what)) return Fail("COLMAP model: " + what, error);
  Map result;
  result.sift = options.sift;
  ImportState state;
  if (!ConvertStructure(model, &result, &state, error)) return false;

  // 1. Local features, and which model point each keypoint observes.
  std::vector<std::vector<int>> point_of_keypoint(result.images.size());
  const bool hloc = !options.features_path.empty();
  if (hloc ? !ReadHlocLocalFeatures(options, model, state, &result, &point_of_keypoint, error)
           : !ExtractAndAssociate(options, model, state, &result, &point_of_keypoint, error,
                                  progress)) {
    return false;
  }

  if (hloc && !options.features_are_sift) {
    const std::string name = HlocNameFromPath(options.features_path, "feats-");
    result.backends.local = {"external", name.empty() ? "hloc" : name, "", ""};
  }

  // 2. 3D points that kept an observation.
  MakePoints(model, state, hloc, point_of_keypoint, &result);
  if (result.points3d.empty())
    return Fail("no 3D point of the COLMAP model kept an observation", error);

  // 3. Retrieval database.
  if (!options.global_path.empty()) {
    if (!ReadHlocGlobalFeatures(options, &result, error)) return false;
    result.backends.global = {"external", "", "", ""};
  } else if (!BuildVladDatabase(options.vlad, options.num_threads, &result, error)) {
    return false;
  }
  if (!result.Validate(error)) return false;
  *map = std::move(result);
  return true;
}

}  // namespace air_hloc
