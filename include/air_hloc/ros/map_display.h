// The map as rviz sees it: its 3D points as a PointCloud2 and its cameras as frustum lines.
// Pure conversions (no node state), published latched by the node after each map load.
#pragma once

#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include <string>

#include "air_hloc/map/map.h"

namespace air_hloc {

// At most max_points of the map's points (x, y, z as float32), an even subsample in the
// map's order so that the cloud covers the whole map; all of them when max_points >= size.
sensor_msgs::PointCloud2 MapPointsToCloud(const Map& map, int max_points,
                                          const std::string& frame_id);

// One LINE_LIST marker with a frustum per map image (apex at the camera centre, the image
// corners at `scale` metres along the optical axis), preceded by a DELETEALL marker so that
// a map swap leaves nothing of the old map in rviz.
visualization_msgs::MarkerArray MapCamerasToMarkers(const Map& map, double scale,
                                                    const std::string& frame_id);

}  // namespace air_hloc
