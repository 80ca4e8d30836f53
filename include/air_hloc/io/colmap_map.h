// A Map to and from a COLMAP sparse model, and a COLMAP (hloc) reconstruction to a Map.
//
// Conventions: COLMAP puts the upper-left pixel's centre at (0.5, 0.5), air_hloc (and hloc's
// feature files) at (0, 0): points2D and principal points are shifted by 0.5 px each way.
// Ids: COLMAP's ids become indices in model order (cameras, images; 3D points that keep an
// observation); export numbers everything from 1.
#pragma once

#include <string>

#include "air_hloc/io/colmap_model.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/map/map.h"

namespace air_hloc {

// Every keypoint of every image becomes a point2D; 3D points get their observations as
// tracks. Colour grey (the map has none).
bool MapToColmapModel(const Map& map, ColmapModel* model, std::string* error);

// A COLMAP camera in air_hloc's pixel convention, and back.
Camera CameraFromColmap(const Camera& colmap_camera);
Camera CameraToColmap(const Camera& camera);

struct ColmapImportOptions {
  // Built-in features (no features file): SIFT settings, and the folder the model's image
  // names are relative to.
  SiftOptions sift;
  std::string image_dir;
  // hloc's local features file (feats-*.h5); empty: SIFT is extracted from the images and
  // associated with the model's tracks by reprojection.
  std::string features_path;
  // The features file holds air_hloc's own SIFT made with `sift` (as air_hloc_export_colmap
  // --features writes it): queries then run that SIFT. Otherwise the map's local backend is
  // "external" (named after feats-NAME.h5), which no query-side extractor here matches.
  bool features_are_sift = false;  // default false
  // hloc's global features file (global-feats-*.h5); empty: a VLAD database is learned from
  // the local descriptors (as air_hloc_build_map does).
  std::string global_path;
  // The global descriptor's name stored in the map (e.g. netvlad, eigenplaces); empty: from
  // the file name, global-feats-NAME.h5 (hloc's naming), else "global".
  std::string global_name;
  VladOptions vlad;
  // Reprojection association (built-in features): a model observation takes the nearest
  // keypoint within this radius (px) of the 3D point's projection.
  double association_radius = 2.0;  // default 2 px
  // hloc features: the model's points2D are the file's keypoints (+0.5); an observed one
  // further than this (px) from its keypoint means the file is not the model's.
  double max_keypoint_offset = 1.0;  // default 1 px
  int num_threads = 0;               // 0: hardware concurrency

  void Check() const;  // Throws std::invalid_argument.
};

bool ImportColmapModel(const ColmapImportOptions& options, const ColmapModel& model, Map* map,
                       std::string* error, const ProgressCallback& progress = nullptr);

// hloc's file names: HlocNameFromPath("a/feats-superpoint-n4096.h5", "feats-") is
// "superpoint-n4096"; "" when the name does not follow the pattern.
std::string HlocNameFromPath(const std::string& path, const std::string& prefix);
// HlocNameFromPath(path, "global-feats-"): "global-feats-netvlad.h5" -> "netvlad".
std::string GlobalNameFromPath(const std::string& path);

}  // namespace air_hloc
