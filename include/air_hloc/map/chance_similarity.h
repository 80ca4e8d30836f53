// How similar the descriptors of two different 3D points of a map are by chance: the floor
// above which a descriptor match near a predicted projection is evidence, not luck.
#pragma once

#include "air_hloc/map/map.h"

namespace air_hloc {

// The similarity (dot product of unit descriptors) that a fraction `rate` of pairs of
// observations of different 3D points reaches or exceeds. The pairs are drawn with a fixed
// seed from the descriptors of up to max_images images spread over the map, so that a map
// always gives the same value. Returns 1 when the map has fewer than two 3D points with
// descriptors (no chance pair exists, so nothing counts as evidence); throws
// std::invalid_argument unless 0 < rate < 1 and samples, max_images > 0.
double ChanceSimilarity(const Map& map, double rate, int samples = 20000, int max_images = 32);

}  // namespace air_hloc
