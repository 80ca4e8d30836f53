// Synthetic 7-Scenes-layout datasets: a textured room with boxes, ray-cast on the CPU.
//
// Everything random comes from one seeded generator per purpose (textures, layout, paths,
// image effects), so a seed always gives byte-identical files on a given build. Textures
// are procedural and different on every surface (blobs, shapes, text, gradients), so that
// SIFT finds plenty of distinctive features and VLAD can tell the walls apart.
#include "air_hloc/sim/scene_generator.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <vector>

#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
// Texture resolution: about one texel per image pixel at 2 m with f = 525.
constexpr double kTexelsPerMeter = 256.0;
// Cap per surface so that large rooms do not need gigabytes of texture (coarser there).
constexpr double kMaxTexelsPerSurface = 24e6;
// Anti-aliasing: samples per pixel along each axis.
constexpr int kSupersample = 2;
constexpr double kCameraHeight = 1.5;

// ---------------------------------------------------------------------------------------
// Random numbers: xoshiro256** seeded through splitmix64. Written out rather than using
// <random> distributions, whose output differs between standard libraries.

uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

class Rng {
 public:
  // stream separates independent uses of the same seed.
  Rng(uint64_t seed, uint64_t stream) {
    uint64_t x = seed ^ (stream * 0xd1342543de82ef95ULL + 0x2545f4914f6cdd1dULL);
    for (uint64_t& v : s_) v = SplitMix64(&x);
  }
  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  int Int(int n) { return std::min(n - 1, static_cast<int>(Uniform() * n)); }
  double LogUniform(double a, double b) { return a * std::exp(Uniform() * std::log(b / a)); }
  double Normal() {
    const double u1 = std::max(Uniform(), 1e-300);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * Uniform());
  }
  bool Chance(double p) { return Uniform() < p; }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

enum Stream : uint64_t {
  kStreamLayout = 1,
  kStreamPaths = 2,
  kStreamHard = 3,
  kStreamTexture = 1000,
  kStreamFrame = 100000,
};

// ---------------------------------------------------------------------------------------
// Procedural textures.

enum class SurfaceKind { kWall, kFloor, kCeiling, kBox };

struct Texture {
  double width_m = 1;
  double height_m = 1;
  double texels_per_m = kTexelsPerMeter;
  std::vector<cv::Mat> levels;  // CV_8UC3 mip pyramid, level 0 full resolution
};

cv::Scalar HsvToBgr(double hue_deg, double saturation, double value) {
  hue_deg = std::fmod(std::fmod(hue_deg, 360.0) + 360.0, 360.0);
  const double c = value * saturation;
  const double x = c * (1 - std::abs(std::fmod(hue_deg / 60.0, 2.0) - 1));
  const double m = value - c;
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(hue_deg / 60.0)) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
      break;
  }
  return cv::Scalar(b + m, g + m, r + m);
}

struct Palette {
  std::vector<cv::Scalar> colors;
  cv::Scalar Pick(Rng* rng) const {
    // Occasional black or white elements give strong, SIFT-friendly contrast.
    if (rng->Chance(0.12)) {
      const double v = rng->Chance(0.5) ? rng->Uniform(0, 40) : rng->Uniform(215, 255);
      return cv::Scalar(v, v, v);
    }
    cv::Scalar c = colors[rng->Int(static_cast<int>(colors.size()))];
    for (int k = 0; k < 3; ++k) c[k] = std::clamp(c[k] + rng->Normal() * 18.0, 0.0, 255.0);
    return c;
  }
};

Palette MakePalette(SurfaceKind kind, Rng* rng) {
  Palette palette;
  const double hue = rng->Uniform(0, 360);
  double v_lo = 40, v_hi = 245, s_lo = 0.15, s_hi = 0.9;
  if (kind == SurfaceKind::kFloor) v_lo = 25, v_hi = 190;
  if (kind == SurfaceKind::kCeiling) v_lo = 120, v_hi = 250, s_hi = 0.35;
  for (int k = 0; k < 6; ++k) {
    double h = hue + rng->Normal() * 35.0;
    if (rng->Chance(0.25)) h += 180.0;
    palette.colors.push_back(HsvToBgr(h, rng->Uniform(s_lo, s_hi), rng->Uniform(v_lo, v_hi)));
  }
  return palette;
}

// Smooth random field: a coarse random grid upsampled with cubic interpolation.
cv::Mat SmoothField(cv::Size size, int grid_w, int grid_h, int channels, double amplitude,
                    Rng* rng) {
  cv::Mat grid(std::max(grid_h, 2), std::max(grid_w, 2), CV_32FC(channels));
  float* data = grid.ptr<float>();
  for (size_t i = 0; i < grid.total() * channels; ++i) {
    data[i] = static_cast<float>(rng->Uniform(-amplitude, amplitude));
  }
  cv::Mat field;
  cv::resize(grid, field, size, 0, 0, cv::INTER_CUBIC);
  return field;
}

void DrawElement(cv::Mat* img, double size_px, const Palette& palette, Rng* rng) {
  const cv::Point2d centre(rng->Uniform(0, img->cols), rng->Uniform(0, img->rows));
  const cv::Scalar color = palette.Pick(rng);
  const int type = rng->Int(100);
  const double angle = rng->Uniform(0, 180);
  // Sub-pixel drawing: OpenCV coordinates with 4 fractional bits.
  constexpr int kShift = 4;
  auto fixed = [](const cv::Point2d& p) {
    return cv::Point(cvRound(p.x * (1 << kShift)), cvRound(p.y * (1 << kShift)));
  };
  if (type < 20) {
    const cv::RotatedRect rect(centre, cv::Size2f(size_px, size_px * rng->Uniform(0.2, 1.0)),
                               static_cast<float>(angle));
    cv::Point2f corners[4];
    rect.points(corners);
    std::vector<cv::Point> pts;
    for (const auto& c : corners) pts.push_back(fixed(c));
    cv::fillConvexPoly(*img, pts, color, cv::LINE_AA, kShift);
  } else if (type < 35) {
    cv::circle(*img, fixed(centre), cvRound(size_px * 0.5 * (1 << kShift)), color, cv::FILLED,
               cv::LINE_AA, kShift);
  } else if (type < 45) {
    const int thickness = std::max(1, static_cast<int>(rng->Uniform(1, 1 + size_px * 0.15)));
    cv::circle(*img, fixed(centre), cvRound(size_px * 0.5 * (1 << kShift)), color,
               std::min(thickness, 12), cv::LINE_AA, kShift);
  } else if (type < 55) {
    cv::ellipse(*img, fixed(centre),
                cv::Size(cvRound(size_px * 0.5 * (1 << kShift)),
                         cvRound(size_px * rng->Uniform(0.1, 0.5) * (1 << kShift))),
                angle, 0, 360, color, cv::FILLED, cv::LINE_AA, kShift);
  } else if (type < 68) {
    std::vector<cv::Point> pts;
    cv::Point2d p = centre;
    const int segments = 1 + rng->Int(4);
    pts.push_back(fixed(p));
    for (int i = 0; i < segments; ++i) {
      const double a = rng->Uniform(0, 2 * kPi);
      p += cv::Point2d(std::cos(a), std::sin(a)) * size_px * rng->Uniform(0.4, 1.2);
      pts.push_back(fixed(p));
    }
    const int thickness = 1 + rng->Int(std::max(1, std::min(8, static_cast<int>(size_px / 8))));
    cv::polylines(*img, std::vector<std::vector<cv::Point>>{pts}, false, color, thickness,
                  cv::LINE_AA, kShift);
  } else if (type < 83) {
    static const int kFonts[] = {cv::FONT_HERSHEY_SIMPLEX,        cv::FONT_HERSHEY_DUPLEX,
                                 cv::FONT_HERSHEY_COMPLEX,        cv::FONT_HERSHEY_TRIPLEX,
                                 cv::FONT_HERSHEY_SCRIPT_SIMPLEX, cv::FONT_HERSHEY_PLAIN};
    static const char kChars[] = "ABCDEFGHJKLMNPQRSTUVWXYZ0123456789abdefghkmnqrt#&@%";
    std::string text;
    const int length = 1 + rng->Int(6);
    for (int i = 0; i < length; ++i) text += kChars[rng->Int(sizeof(kChars) - 1)];
    const int font = kFonts[rng->Int(6)];
    int baseline = 0;
    const cv::Size unit = cv::getTextSize(text, font, 1.0, 1, &baseline);
    const double scale = std::max(0.3, size_px / std::max(1, unit.height));
    const int thickness =
        std::max(1, std::min(10, static_cast<int>(scale * rng->Uniform(0.6, 2.0))));
    cv::putText(*img, text, cv::Point(cvRound(centre.x), cvRound(centre.y)), font, scale, color,
                thickness, cv::LINE_AA);
  } else if (type < 94) {
    const int n = 3 + rng->Int(4);
    std::vector<cv::Point> pts;
    for (int i = 0; i < n; ++i) {
      const double a = 2 * kPi * (i + rng->Uniform(0, 0.8)) / n;
      const double r = size_px * 0.5 * rng->Uniform(0.4, 1.0);
      pts.push_back(fixed(centre + cv::Point2d(std::cos(a), std::sin(a)) * r));
    }
    cv::fillPoly(*img, std::vector<std::vector<cv::Point>>{pts}, color, cv::LINE_AA, kShift);
  } else {
    // A patch of coloured noise: fine, irregular detail like a photographed texture.
    const int w = std::max(4, static_cast<int>(size_px));
    const int h = std::max(4, static_cast<int>(size_px * rng->Uniform(0.4, 1.0)));
    const cv::Rect rect(cvRound(centre.x) - w / 2, cvRound(centre.y) - h / 2, w, h);
    const cv::Rect clipped = rect & cv::Rect(0, 0, img->cols, img->rows);
    if (clipped.area() == 0) return;
    cv::Mat patch = SmoothField(rect.size(), std::max(2, w / 5), std::max(2, h / 5), 3, 90, rng);
    patch += cv::Scalar(color[0], color[1], color[2]);
    cv::Mat patch8;
    patch.convertTo(patch8, CV_8UC3);
    patch8(cv::Rect(clipped.x - rect.x, clipped.y - rect.y, clipped.width, clipped.height))
        .copyTo((*img)(clipped));
  }
}

Texture MakeTexture(double width_m, double height_m, SurfaceKind kind, Rng* rng) {
  Texture texture;
  texture.width_m = width_m;
  texture.height_m = height_m;
  const double texels_per_m =
      std::min(kTexelsPerMeter, std::sqrt(kMaxTexelsPerSurface / (width_m * height_m)));
  texture.texels_per_m = texels_per_m;
  const cv::Size size(std::max(8, static_cast<int>(std::ceil(width_m * texels_per_m))),
                      std::max(8, static_cast<int>(std::ceil(height_m * texels_per_m))));
  const Palette palette = MakePalette(kind, rng);

  // Base: smooth colour gradient between a few palette colours, plus blotches at two scales.
  cv::Mat base_grid(3, 3, CV_32FC3);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      const cv::Scalar color = palette.colors[rng->Int(static_cast<int>(palette.colors.size()))];
      base_grid.at<cv::Vec3f>(r, c) = cv::Vec3f(color[0], color[1], color[2]);
    }
  }
  cv::Mat base;
  cv::resize(base_grid, base, size, 0, 0, cv::INTER_LINEAR);
  const int coarse_w = static_cast<int>(width_m * 3) + 2,
            coarse_h = static_cast<int>(height_m * 3) + 2;
  base += SmoothField(size, coarse_w, coarse_h, 3, 30, rng);
  const int fine_w = static_cast<int>(width_m * 14) + 2,
            fine_h = static_cast<int>(height_m * 14) + 2;
  cv::Mat fine = SmoothField(size, fine_w, fine_h, 1, 14, rng);
  cv::Mat fine3;
  cv::merge(std::vector<cv::Mat>{fine, fine, fine}, fine3);
  base += fine3;
  cv::Mat img;
  base.convertTo(img, CV_8UC3);

  // Elements, largest first so that small ones sit on top (multi-scale structure).
  double density = 45;  // per square metre
  if (kind == SurfaceKind::kFloor) density = 30;
  if (kind == SurfaceKind::kCeiling) density = 10;
  if (kind == SurfaceKind::kBox) density = 60;
  const int count = static_cast<int>(density * width_m * height_m) + 3;
  std::vector<double> sizes(count);
  for (double& s : sizes) s = rng->LogUniform(0.012, 0.45) * texels_per_m;
  std::sort(sizes.begin(), sizes.end(), std::greater<double>());
  for (double s : sizes) DrawElement(&img, s, palette, rng);

  // Soften the drawn edges a little and add fine grain so flat areas are not perfectly flat.
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  cv::Mat grain(img.size(), CV_16SC3);
  cv::RNG cv_rng(rng->Next());
  cv_rng.fill(grain, cv::RNG::NORMAL, 0, 4);
  cv::Mat img16;
  img.convertTo(img16, CV_16SC3);
  img16 += grain;
  img16.convertTo(img, CV_8UC3);

  texture.levels.push_back(img);
  while (texture.levels.back().cols > 8 && texture.levels.back().rows > 8) {
    cv::Mat down;
    cv::pyrDown(texture.levels.back(), down);
    texture.levels.push_back(down);
  }
  return texture;
}

inline Eigen::Vector3f SampleLevel(const cv::Mat& img, double x, double y) {
  x = std::clamp(x, 0.0, img.cols - 1.0);
  y = std::clamp(y, 0.0, img.rows - 1.0);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const uint8_t* r0 = img.ptr<uint8_t>(y0);
  const uint8_t* r1 = img.ptr<uint8_t>(y1);
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    const float top = r0[3 * x0 + c] + fx * (r0[3 * x1 + c] - r0[3 * x0 + c]);
    const float bottom = r1[3 * x0 + c] + fx * (r1[3 * x1 + c] - r1[3 * x0 + c]);
    out[c] = top + fy * (bottom - top);
  }
  return out;
}

// Trilinear (mip-mapped) lookup; (s, t) in metres with t upwards; footprint in level-0 texels.
Eigen::Vector3f SampleTexture(const Texture& texture, double s, double t, double footprint) {
  const int num_levels = static_cast<int>(texture.levels.size());
  // log2 from the float's exponent and mantissa bits, linear within an octave: plenty for
  // choosing mip levels, and much cheaper than std::log2.
  const float x = static_cast<float>(std::max(footprint, 1e-6));
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof(bits));
  const double log2_x = static_cast<int>((bits >> 23) & 0xff) - 127 +
                        static_cast<double>(bits & 0x7fffff) / (1 << 23);
  const double level = std::clamp(log2_x, 0.0, num_levels - 1.0);
  const int l0 = static_cast<int>(level);
  const int l1 = std::min(l0 + 1, num_levels - 1);
  const float w = static_cast<float>(level - l0);
  auto at = [&](int l) {
    const cv::Mat& img = texture.levels[l];
    // Texel i covers [i, i+1) in continuous coordinates, so its centre is at i + 0.5.
    const double x = s / texture.width_m * img.cols - 0.5;
    const double y = (texture.height_m - t) / texture.height_m * img.rows - 0.5;
    return SampleLevel(img, x, y);
  };
  const Eigen::Vector3f a = at(l0);
  if (l1 == l0 || w <= 0) return a;
  return a + w * (at(l1) - a);
}

// ---------------------------------------------------------------------------------------
// Scene geometry: the room [0, X] x [0, Y] x [0, Z] seen from inside, and boxes on the floor
// (rotated about z) seen from outside.

struct Box {
  Eigen::Vector2d centre;
  double hx = 0.5, hy = 0.5, height = 1;
  double cos_yaw = 1, sin_yaw = 0;
  int texture[5] = {0, 0, 0, 0, 0};  // faces +x, -x, +y, -y, top
  // Half extents of the world-aligned bounding rectangle.
  double ext_x = 0.5, ext_y = 0.5;
  // Bounding sphere, for a cheap rejection before the slab test.
  Eigen::Vector3d sphere_centre = Eigen::Vector3d::Zero();
  double sphere_radius2 = 1;
};

struct Scene {
  double size[3] = {8, 6, 3};
  std::vector<Texture> textures;
  int room_texture[6] = {0, 1, 2, 3, 4, 5};  // x=0, x=X, y=0, y=Y, floor, ceiling
  std::vector<Box> boxes;
  Eigen::Vector3d light = Eigen::Vector3d(4, 3, 2.7);
};

struct Hit {
  double t = 1e30;  // ray parameter; the direction has camera z = 1, so t is the depth
  int texture = -1;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double s = 0, u = 0;  // surface coordinates (m), u upwards on vertical faces
};

// The face where a ray from inside leaves the room.
void CastRoom(const Scene& scene, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(d[axis]) < 1e-12) continue;
    const bool positive = d[axis] > 0;
    const double bound = positive ? scene.size[axis] : 0.0;
    const double t = (bound - o[axis]) / d[axis];
    if (t <= 0 || t >= hit->t) continue;
    const Eigen::Vector3d p = o + t * d;
    const double X = scene.size[0], Y = scene.size[1];
    hit->t = t;
    hit->normal = Eigen::Vector3d::Zero();
    hit->normal[axis] = positive ? -1 : 1;
    // s runs to the viewer's right so that text on the walls is not mirrored.
    if (axis == 0) {
      hit->texture = scene.room_texture[positive ? 1 : 0];
      hit->s = positive ? Y - p.y() : p.y();
      hit->u = p.z();
    } else if (axis == 1) {
      hit->texture = scene.room_texture[positive ? 3 : 2];
      hit->s = positive ? p.x() : X - p.x();
      hit->u = p.z();
    } else {
      hit->texture = scene.room_texture[positive ? 5 : 4];
      hit->s = p.x();
      hit->u = p.y();
    }
  }
}

// Slab test in the box frame; returns the entry parameter and face, or false.
bool IntersectBox(const Box& box, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                  double* t_hit, int* face, Eigen::Vector3d* local_hit) {
  // Most rays miss most boxes: reject with the bounding sphere first.
  const Eigen::Vector3d oc = box.sphere_centre - o;
  const double along = oc.dot(d);
  const double dd = d.squaredNorm();
  if (oc.squaredNorm() - along * along / dd > box.sphere_radius2) return false;
  if (along < 0 && oc.squaredNorm() > box.sphere_radius2) return false;  // behind the origin
  const double ox = o.x() - box.centre.x(), oy = o.y() - box.centre.y();
  const Eigen::Vector3d lo(box.cos_yaw * ox + box.sin_yaw * oy,
                           -box.sin_yaw * ox + box.cos_yaw * oy, o.z());
  const Eigen::Vector3d ld(box.cos_yaw * d.x() + box.sin_yaw * d.y(),
                           -box.sin_yaw * d.x() + box.cos_yaw * d.y(), d.z());
  const double lower[3] = {-box.hx, -box.hy, 0.0};
  const double upper[3] = {box.hx, box.hy, box.height};
  double t_near = -1e30, t_far = 1e30;
  int near_axis = -1;
  bool near_positive = false;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(ld[a]) < 1e-12) {
      if (lo[a] < lower[a] || lo[a] > upper[a]) return false;
      continue;
    }
    double t0 = (lower[a] - lo[a]) / ld[a];
    double t1 = (upper[a] - lo[a]) / ld[a];
    // Entering through the lower plane means the face with the negative normal.
    bool positive_face = false;
    if (t0 > t1) {
      std::swap(t0, t1);
      positive_face = true;
    }
    if (t0 > t_near) {
      t_near = t0;
      near_axis = a;
      near_positive = positive_face;
    }
    t_far = std::min(t_far, t1);
  }
  if (near_axis < 0 || t_near > t_far || t_near <= 1e-9 || t_near >= t_max) return false;
  if (near_axis == 2 && !near_positive) return false;  // bottom face sits on the floor
  *t_hit = t_near;
  *face = near_axis == 0 ? (near_positive ? 0 : 1) : near_axis == 1 ? (near_positive ? 2 : 3) : 4;
  *local_hit = lo + t_near * ld;
  return true;
}

void CastBoxes(const Scene& scene, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  for (const Box& box : scene.boxes) {
    double t;
    int face;
    Eigen::Vector3d p;
    if (!IntersectBox(box, o, d, hit->t, &t, &face, &p)) continue;
    hit->t = t;
    hit->texture = box.texture[face];
    Eigen::Vector3d local_normal = Eigen::Vector3d::Zero();
    switch (face) {
      case 0:
        local_normal.x() = 1;
        hit->s = p.y() + box.hy;
        hit->u = p.z();
        break;
      case 1:
        local_normal.x() = -1;
        hit->s = box.hy - p.y();
        hit->u = p.z();
        break;
      case 2:
        local_normal.y() = 1;
        hit->s = box.hx - p.x();
        hit->u = p.z();
        break;
      case 3:
        local_normal.y() = -1;
        hit->s = p.x() + box.hx;
        hit->u = p.z();
        break;
      default:
        local_normal.z() = 1;
        hit->s = p.x() + box.hx;
        hit->u = p.y() + box.hy;
        break;
    }
    hit->normal = Eigen::Vector3d(box.cos_yaw * local_normal.x() - box.sin_yaw * local_normal.y(),
                                  box.sin_yaw * local_normal.x() + box.cos_yaw * local_normal.y(),
                                  local_normal.z());
  }
}

Hit Cast(const Scene& scene, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  Hit hit;
  CastRoom(scene, o, d, &hit);
  CastBoxes(scene, o, d, &hit);
  return hit;
}

bool InShadow(const Scene& scene, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = scene.light - p;
  for (const Box& box : scene.boxes) {
    double t;
    int face;
    Eigen::Vector3d local;
    if (IntersectBox(box, p, d, 1.0, &t, &face, &local)) return true;
  }
  return false;
}

Eigen::Vector3f Shade(const Scene& scene, const Hit& hit, const Eigen::Vector3d& o,
                      const Eigen::Vector3d& d, double focal) {
  const Texture& texture = scene.textures[hit.texture];
  const Eigen::Vector3d p = o + hit.t * d;
  const double cos_view = std::abs(hit.normal.dot(d)) / d.norm();
  // Pixel footprint on the surface: t / f across the ray, stretched by the incidence angle
  // (square root: a compromise between blur and aliasing at grazing angles).
  const double footprint =
      hit.t / (focal * kSupersample) / std::sqrt(std::max(cos_view, 0.05)) * texture.texels_per_m;
  const Eigen::Vector3f albedo = SampleTexture(texture, hit.s, hit.u, footprint);
  const Eigen::Vector3d to_light = scene.light - p;
  const double distance = to_light.norm();
  double diffuse = std::max(0.0, hit.normal.dot(to_light) / distance);
  if (diffuse > 0 && InShadow(scene, p + 1e-6 * hit.normal)) diffuse = 0;
  const double light = 0.5 + 0.75 * diffuse / (1.0 + 0.015 * distance * distance);
  return albedo * static_cast<float>(light);
}

// ---------------------------------------------------------------------------------------
// Layout.

// Boxes stand in a band along the walls; cameras stay inside the inner region.
double BoxBand(const SceneGeneratorOptions& o) {
  return std::clamp(0.15 * std::min(o.room_x, o.room_y), 0.6, 1.2);
}
// Largest query offset from its reference path plus clearance.
constexpr double kQueryOffsetMax = 0.5;
double QueryOffsetMax(const SceneGeneratorOptions& o) {
  return std::max(kQueryOffsetMax, o.query_path_offset_m);
}
double PathMargin(const SceneGeneratorOptions& o) { return BoxBand(o) + QueryOffsetMax(o) + 0.3; }

uint64_t LayoutSeed(const SceneGeneratorOptions& o) {
  return o.foreign_layout_seed != 0 ? o.foreign_layout_seed : o.seed;
}

Scene MakeScene(const SceneGeneratorOptions& options) {
  Scene scene;
  scene.size[0] = options.room_x;
  scene.size[1] = options.room_y;
  scene.size[2] = options.room_z;
  const double X = options.room_x, Y = options.room_y, Z = options.room_z;
  int texture_stream = 0;
  auto add_texture = [&](double w, double h, SurfaceKind kind) {
    Rng rng(options.seed, kStreamTexture + texture_stream++);
    scene.textures.push_back(MakeTexture(w, h, kind, &rng));
    return static_cast<int>(scene.textures.size()) - 1;
  };
  scene.room_texture[0] = add_texture(Y, Z, SurfaceKind::kWall);
  scene.room_texture[1] = add_texture(Y, Z, SurfaceKind::kWall);
  scene.room_texture[2] = add_texture(X, Z, SurfaceKind::kWall);
  scene.room_texture[3] = add_texture(X, Z, SurfaceKind::kWall);
  scene.room_texture[4] = add_texture(X, Y, SurfaceKind::kFloor);
  scene.room_texture[5] = add_texture(X, Y, SurfaceKind::kCeiling);
  if (options.foreign_layout_seed != 0) {
    // Another place hung with the same pictures: each wall shows its opposite's.
    std::swap(scene.room_texture[0], scene.room_texture[1]);
    std::swap(scene.room_texture[2], scene.room_texture[3]);
  }

  Rng rng(LayoutSeed(options), kStreamLayout);
  scene.light = Eigen::Vector3d(X * rng.Uniform(0.35, 0.65), Y * rng.Uniform(0.35, 0.65), Z - 0.25);
  const double band = BoxBand(options);
  for (int b = 0; b < options.num_boxes; ++b) {
    for (int attempt = 0; attempt < 100; ++attempt) {
      Box box;
      const int wall = rng.Int(4);  // 0: y=0, 1: y=Y, 2: x=0, 3: x=X
      const double along = rng.Uniform(0.25, 0.8);
      const double depth = rng.Uniform(0.15, std::min(0.4, band * 0.4));
      box.height =
          rng.Chance(0.2) ? rng.Uniform(1.7, std::min(2.2, Z - 0.3)) : rng.Uniform(0.3, 1.3);
      const double wall_angle = (wall < 2 ? 0.0 : kPi / 2) + rng.Uniform(-12, 12) * kDeg;
      box.hx = along;
      box.hy = depth;
      box.cos_yaw = std::cos(wall_angle);
      box.sin_yaw = std::sin(wall_angle);
      box.ext_x = std::abs(box.hx * box.cos_yaw) + std::abs(box.hy * box.sin_yaw);
      box.ext_y = std::abs(box.hx * box.sin_yaw) + std::abs(box.hy * box.cos_yaw);
      const double ext_perp = wall < 2 ? box.ext_y : box.ext_x;
      const double ext_along = wall < 2 ? box.ext_x : box.ext_y;
      const double wall_length = wall < 2 ? X : Y;
      if (band - ext_perp < ext_perp + 0.03 || wall_length < 2 * ext_along + 0.2) continue;
      const double d = rng.Uniform(ext_perp + 0.03, band - ext_perp);
      const double a = rng.Uniform(ext_along + 0.1, wall_length - ext_along - 0.1);
      switch (wall) {
        case 0:
          box.centre = Eigen::Vector2d(a, d);
          break;
        case 1:
          box.centre = Eigen::Vector2d(a, Y - d);
          break;
        case 2:
          box.centre = Eigen::Vector2d(d, a);
          break;
        default:
          box.centre = Eigen::Vector2d(X - d, a);
          break;
      }
      bool overlaps = false;
      for (const Box& other : scene.boxes) {
        if (std::abs(other.centre.x() - box.centre.x()) < other.ext_x + box.ext_x + 0.1 &&
            std::abs(other.centre.y() - box.centre.y()) < other.ext_y + box.ext_y + 0.1) {
          overlaps = true;
        }
      }
      if (overlaps) continue;
      box.sphere_centre = Eigen::Vector3d(box.centre.x(), box.centre.y(), box.height / 2);
      box.sphere_radius2 = box.hx * box.hx + box.hy * box.hy + box.height * box.height / 4;
      // Faces: +x and -x are hy-wide, +y and -y hx-wide, top 2hx x 2hy.
      box.texture[0] = add_texture(2 * box.hy, box.height, SurfaceKind::kBox);
      box.texture[1] = add_texture(2 * box.hy, box.height, SurfaceKind::kBox);
      box.texture[2] = add_texture(2 * box.hx, box.height, SurfaceKind::kBox);
      box.texture[3] = add_texture(2 * box.hx, box.height, SurfaceKind::kBox);
      box.texture[4] = add_texture(2 * box.hx, 2 * box.hy, SurfaceKind::kBox);
      scene.boxes.push_back(box);
      break;
    }
  }
  return scene;
}

// ---------------------------------------------------------------------------------------
// Camera paths. Mapping sequences are loops around the room centre looking outward at the
// walls with a sweeping yaw; query sequences follow a mapping loop at a varying radial offset
// with extra rotation.

struct CameraPose {
  Eigen::Matrix3d world_from_cam_rotation;  // columns: right, down, forward
  Eigen::Vector3d centre;
};

CameraPose MakePose(const Eigen::Vector3d& centre, double yaw, double pitch, double roll) {
  const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                                std::sin(pitch));
  const Eigen::Vector3d right0 = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down0 = forward.cross(right0);
  CameraPose pose;
  pose.centre = centre;
  pose.world_from_cam_rotation.col(0) = std::cos(roll) * right0 + std::sin(roll) * down0;
  pose.world_from_cam_rotation.col(1) = -std::sin(roll) * right0 + std::cos(roll) * down0;
  pose.world_from_cam_rotation.col(2) = forward;
  return pose;
}

struct LoopPath {
  double rx = 1, ry = 1, phase = 0, direction = 1;
  double yaw_offset = 0, yaw_amplitude = 0, yaw_frequency = 2, yaw_phase = 0;
  double pitch_phase = 0, roll_phase = 0, height_phase = 0, wobble_phase = 0;
};

struct QueryPath {
  int reference = 0;
  double start = 0, span = 1.6 * kPi, offset_sign = 1, offset_phase = 0;
  double yaw_bias = 0, yaw_phase = 0, pitch_phase = 0, height_phase = 0;
};

struct PathPoint {
  Eigen::Vector2d position;
  double outward = 0;  // direction from the room centre (rad)
};

PathPoint LoopPoint(const SceneGeneratorOptions& o, const LoopPath& path, double theta) {
  const Eigen::Vector2d centre(o.room_x / 2, o.room_y / 2);
  const double wobble = 1.0 + 0.06 * std::sin(3 * theta + path.wobble_phase);
  PathPoint p;
  p.position =
      centre + wobble * Eigen::Vector2d(path.rx * std::cos(theta), path.ry * std::sin(theta));
  p.outward = std::atan2(p.position.y() - centre.y(), p.position.x() - centre.x());
  return p;
}

double LoopYaw(const LoopPath& path, const PathPoint& p, double theta) {
  return p.outward + path.yaw_offset +
         path.yaw_amplitude * std::sin(path.yaw_frequency * theta + path.yaw_phase);
}

CameraPose MappingPose(const SceneGeneratorOptions& o, const LoopPath& path, double theta) {
  const PathPoint p = LoopPoint(o, path, theta);
  const double height = kCameraHeight + 0.12 * std::sin(2 * theta + path.height_phase);
  const double pitch = (-5.0 + 6.0 * std::sin(3 * theta + path.pitch_phase)) * kDeg;
  const double roll = 3.0 * std::sin(2 * theta + path.roll_phase) * kDeg;
  return MakePose(Eigen::Vector3d(p.position.x(), p.position.y(), height), LoopYaw(path, p, theta),
                  pitch, roll);
}

// Wide baseline: the loop moved out by the offset along its normal, travelled the other way
// and looking ahead along the travel, where the mapping run looked outward, sideways to its
// travel.
CameraPose WideBaselineQueryPose(const SceneGeneratorOptions& o, const LoopPath& loop,
                                 const QueryPath& q, double theta) {
  const PathPoint p = LoopPoint(o, loop, theta);
  const double step = 1e-4;
  const Eigen::Vector2d tangent =
      (LoopPoint(o, loop, theta + step).position - LoopPoint(o, loop, theta - step).position)
          .normalized();
  Eigen::Vector2d normal(tangent.y(), -tangent.x());
  if (normal.dot(p.position - Eigen::Vector2d(o.room_x / 2, o.room_y / 2)) < 0) normal = -normal;
  const Eigen::Vector2d position = p.position + o.query_path_offset_m * normal;
  const Eigen::Vector2d travel = q.span < 0 ? -tangent : tangent;
  const double yaw = std::atan2(travel.y(), travel.x()) + q.yaw_bias +
                     10.0 * kDeg * std::sin(1.3 * theta + q.yaw_phase);
  const double pitch = (-4.0 + 7.0 * std::sin(2.3 * theta + q.pitch_phase)) * kDeg;
  const double roll = 2.0 * std::sin(1.1 * theta + q.pitch_phase) * kDeg;
  const double height = kCameraHeight + 0.15 * std::sin(1.9 * theta + q.height_phase);
  return MakePose(Eigen::Vector3d(position.x(), position.y(), height), yaw, pitch, roll);
}

CameraPose QueryPose(const SceneGeneratorOptions& o, const LoopPath& loop, const QueryPath& q,
                     double theta) {
  if (o.query_path_offset_m > 0) return WideBaselineQueryPose(o, loop, q, theta);
  PathPoint p = LoopPoint(o, loop, theta);
  const double offset =
      q.offset_sign *
      (0.1 + (kQueryOffsetMax - 0.1) * (0.5 + 0.5 * std::sin(1.7 * theta + q.offset_phase)));
  p.position += offset * Eigen::Vector2d(std::cos(p.outward), std::sin(p.outward));
  const double yaw =
      LoopYaw(loop, p, theta) + q.yaw_bias + 12.0 * kDeg * std::sin(1.3 * theta + q.yaw_phase);
  const double pitch = (-4.0 + 7.0 * std::sin(2.3 * theta + q.pitch_phase)) * kDeg;
  const double roll = 2.0 * std::sin(1.1 * theta + q.pitch_phase) * kDeg;
  const double height = kCameraHeight + 0.15 * std::sin(1.9 * theta + q.height_phase);
  return MakePose(Eigen::Vector3d(p.position.x(), p.position.y(), height), yaw, pitch, roll);
}

// ---------------------------------------------------------------------------------------
// Rendering and image effects.

struct Frame {
  cv::Mat color;  // CV_32FC3, BGR 0..255
  cv::Mat depth;  // CV_32F metres along the optical axis
};

// Sample positions in a pixel: its centre (for depth), then the supersamples.
constexpr int kSamplesPerPixel = 1 + kSupersample * kSupersample;

Eigen::Vector2d SampleOffset(int sample) {
  if (sample == 0) return Eigen::Vector2d::Zero();
  const int sx = (sample - 1) % kSupersample, sy = (sample - 1) / kSupersample;
  return Eigen::Vector2d((sx + 0.5) / kSupersample - 0.5, (sy + 0.5) / kSupersample - 0.5);
}

// Viewing rays (x/z, y/z) of every sample of a distorted camera, undistorted once per camera
// (iteratively, so too slow per frame); NaN where no ray reaches. A pinhole needs no table.
class RayTable {
 public:
  explicit RayTable(const Camera& camera) : camera_(camera) {
    if (!camera.HasDistortion()) return;
    rays_.resize(static_cast<size_t>(camera.width) * camera.height * kSamplesPerPixel);
    cv::parallel_for_(cv::Range(0, camera.height), [&](const cv::Range& rows) {
      for (int v = rows.start; v < rows.end; ++v) {
        for (int u = 0; u < camera.width; ++u) {
          for (int k = 0; k < kSamplesPerPixel; ++k)
            rays_[Index(u, v, k)] =
                camera.ImageToNormalized(Eigen::Vector2d(u, v) + SampleOffset(k));
        }
      }
    });
  }
  // The ray through sample k of pixel (u, v), z = 1.
  Eigen::Vector3d Ray(int u, int v, int k) const {
    if (rays_.empty()) {
      const Eigen::Vector2d d = SampleOffset(k);
      return Eigen::Vector3d((u + d.x() - camera_.PrincipalX()) / camera_.FocalX(),
                             (v + d.y() - camera_.PrincipalY()) / camera_.FocalY(), 1);
    }
    return rays_[Index(u, v, k)].homogeneous();
  }
  const Camera& camera() const { return camera_; }

 private:
  size_t Index(int u, int v, int k) const {
    return (static_cast<size_t>(v) * camera_.width + u) * kSamplesPerPixel + k;
  }
  Camera camera_;
  std::vector<Eigen::Vector2d> rays_;
};

Frame Render(const Scene& scene, const RayTable& rays, const CameraPose& pose) {
  const Camera& camera = rays.camera();
  Frame frame;
  frame.color.create(camera.height, camera.width, CV_32FC3);
  frame.depth.create(camera.height, camera.width, CV_32F);
  const double focal = camera.FocalX();
  const Eigen::Matrix3d& R = pose.world_from_cam_rotation;
  const Eigen::Vector3d& origin = pose.centre;
  cv::parallel_for_(cv::Range(0, camera.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      cv::Vec3f* color_row = frame.color.ptr<cv::Vec3f>(v);
      float* depth_row = frame.depth.ptr<float>(v);
      for (int u = 0; u < camera.width; ++u) {
        const Eigen::Vector3d centre_ray = rays.Ray(u, v, 0);
        depth_row[u] =
            centre_ray.allFinite() ? static_cast<float>(Cast(scene, origin, R * centre_ray).t) : 0;
        Eigen::Vector3f sum = Eigen::Vector3f::Zero();
        for (int k = 1; k < kSamplesPerPixel; ++k) {
          const Eigen::Vector3d ray = rays.Ray(u, v, k);
          if (!ray.allFinite()) continue;  // outside the image circle: black
          const Eigen::Vector3d d = R * ray;
          const Hit hit = Cast(scene, origin, d);
          sum += Shade(scene, hit, origin, d, focal);
        }
        sum /= static_cast<float>(kSupersample * kSupersample);
        color_row[u] = cv::Vec3f(sum[0], sum[1], sum[2]);
      }
    }
  });
  return frame;
}

enum class Condition { kMapping, kDay, kNight, kBlur };

const char* ConditionName(Condition c) {
  switch (c) {
    case Condition::kNight:
      return "night";
    case Condition::kBlur:
      return "blur";
    default:
      return "day";
  }
}

// Photometric changes of a query (exposure, tint), blur and sensor noise; returns 8-bit BGR.
cv::Mat ApplyCamera(const cv::Mat& color, Condition condition, Rng* rng) {
  cv::Mat img = color.clone();
  double gain = 1, gamma = 1, noise = 1.5;
  cv::Vec3f tint(1, 1, 1);
  if (condition == Condition::kDay || condition == Condition::kBlur) {
    gain = rng->Uniform(0.8, 1.2);
    gamma = rng->Uniform(0.85, 1.15);
    for (int c = 0; c < 3; ++c) tint[c] = static_cast<float>(rng->Uniform(0.94, 1.06));
    noise = 2.0;
  } else if (condition == Condition::kNight) {
    gain = rng->Uniform(0.22, 0.38);
    gamma = rng->Uniform(1.1, 1.4);
    tint = cv::Vec3f(0.75f, 0.95f, 1.12f);  // warm: less blue, more red
    noise = rng->Uniform(5, 9);
  }
  if (condition == Condition::kBlur) {
    const int length = 7 + rng->Int(8);
    const double angle = rng->Uniform(0, kPi);
    // Antialiased drawing needs 8 bits; the kernel is normalised in float afterwards.
    constexpr int kShift = 4;
    cv::Mat kernel8 = cv::Mat::zeros(length + 2, length + 2, CV_8U);
    const cv::Point2d c((length + 1) / 2.0, (length + 1) / 2.0);
    const cv::Point2d half(std::cos(angle) * (length - 1) / 2.0,
                           std::sin(angle) * (length - 1) / 2.0);
    auto fixed = [](const cv::Point2d& p) {
      return cv::Point(cvRound(p.x * (1 << kShift)), cvRound(p.y * (1 << kShift)));
    };
    cv::line(kernel8, fixed(c - half), fixed(c + half), cv::Scalar(255), 1, cv::LINE_AA, kShift);
    cv::Mat kernel;
    kernel8.convertTo(kernel, CV_32F);
    kernel /= cv::sum(kernel)[0];
    cv::filter2D(img, img, -1, kernel, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  }
  if (gain != 1 || gamma != 1 || tint != cv::Vec3f(1, 1, 1)) {
    img.forEach<cv::Vec3f>([&](cv::Vec3f& p, const int*) {
      for (int c = 0; c < 3; ++c) {
        const float x = std::clamp(p[c] / 255.0f, 0.0f, 1.0f);
        p[c] = static_cast<float>(255.0 * gain * tint[c] * std::pow(x, gamma));
      }
    });
  }
  cv::Mat grain(img.size(), CV_32FC3);
  cv::RNG cv_rng(rng->Next());
  cv_rng.fill(grain, cv::RNG::NORMAL, 0, noise);
  img += grain;
  cv::Mat out;
  img.convertTo(out, CV_8UC3);
  return out;
}

std::string FormatPose(const CameraPose& pose) {
  std::string text;
  char line[256];
  for (int r = 0; r < 3; ++r) {
    const Eigen::Matrix3d& R = pose.world_from_cam_rotation;
    std::snprintf(line, sizeof(line), "%.9f %.9f %.9f %.9f\n", R(r, 0), R(r, 1), R(r, 2),
                  pose.centre[r]);
    text += line;
  }
  text += "0.000000000 0.000000000 0.000000000 1.000000000\n";
  return text;
}

bool WriteEncoded(const std::string& path, const std::string& ext, const cv::Mat& img,
                  const std::vector<int>& params, std::string* error) {
  std::vector<uchar> buffer;
  if (!cv::imencode(ext, img, buffer, params)) {
    if (error) *error = "cannot encode " + path;
    return false;
  }
  return WriteFileAtomically(path, std::string(buffer.begin(), buffer.end()), error);
}

bool WriteFrame(const std::string& dir, int index, const SceneGeneratorOptions& o,
                const CameraPose& pose, const Frame& frame, const cv::Mat& image, bool with_depth,
                std::string* error) {
  char stem[64];
  std::snprintf(stem, sizeof(stem), "frame-%06d", index);
  const std::string base = JoinPath(dir, stem);
  if (!WriteEncoded(base + ".color.jpg", ".jpg", image, {cv::IMWRITE_JPEG_QUALITY, 95}, error) ||
      !WriteFileAtomically(base + ".pose.txt", FormatPose(pose), error)) {
    return false;
  }
  if (!with_depth) return true;
  const int step = o.half_resolution_depth ? 2 : 1;
  // Depth pixel (u, v) is image pixel (step u, step v).
  cv::Mat depth((o.height + step - 1) / step, (o.width + step - 1) / step, CV_16U);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double mm = std::round(frame.depth.at<float>(v * step, u * step) * 1000.0);
      depth.at<uint16_t>(v, u) = static_cast<uint16_t>(std::clamp(mm, 0.0, 65535.0));
    }
  }
  return WriteEncoded(base + ".depth.png", ".png", depth, {}, error);
}

bool InsideAnyBox(const Scene& scene, const Eigen::Vector3d& c, double clearance) {
  for (const Box& box : scene.boxes) {
    if (std::abs(c.x() - box.centre.x()) < box.ext_x + clearance &&
        std::abs(c.y() - box.centre.y()) < box.ext_y + clearance &&
        c.z() < box.height + clearance) {
      return true;
    }
  }
  return false;
}

// Creates a sequence folder, removing frames of an earlier, larger scene.
bool PrepareSequenceDir(const std::string& dir, std::string* error) {
  if (!MakeDirectories(dir, error)) return false;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.path().filename().string().rfind("frame-", 0) == 0) {
      std::filesystem::remove(entry.path(), ec);
    }
  }
  if (ec) {
    if (error) *error = "cannot clean " + dir + ": " + ec.message();
    return false;
  }
  return true;
}

std::string SequenceDir(int sequence) {
  char name[32];
  std::snprintf(name, sizeof(name), "seq-%02d", sequence);
  return name;
}

}  // namespace

void SceneGeneratorOptions::Check() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("SceneGeneratorOptions: " + what);
  };
  require(width >= 16 && width <= 8192 && height >= 16 && height <= 8192,
          "width and height must be in [16, 8192]");
  require(std::isfinite(focal) && focal > 0, "focal must be positive");
  require(num_db_sequences >= 1, "num_db_sequences must be at least 1");
  require(db_frames_per_sequence >= 1, "db_frames_per_sequence must be at least 1");
  require(num_query_sequences >= 0, "num_query_sequences must not be negative");
  require(query_frames_per_sequence >= 1, "query_frames_per_sequence must be at least 1");
  require(num_db_sequences + num_query_sequences <= 99, "at most 99 sequences (seq-01..seq-99)");
  require(db_frames_per_sequence <= 100000 && query_frames_per_sequence <= 100000,
          "at most 100000 frames per sequence");
  require(std::isfinite(room_x) && std::isfinite(room_y) && room_x >= 4.5 && room_y >= 4.5 &&
              room_x <= 100 && room_y <= 100,
          "room_x and room_y must be in [4.5, 100] m");
  require(std::isfinite(room_z) && room_z >= 2.2 && room_z <= 20, "room_z must be in [2.2, 20] m");
  require(num_boxes >= 0 && num_boxes <= 100, "num_boxes must be in [0, 100]");
  require(hard_query_fraction >= 0 && hard_query_fraction <= 1,
          "hard_query_fraction must be in [0, 1]");
  require(std::isfinite(query_focal) && query_focal >= 0, "query_focal must be >= 0");
  require(std::isfinite(query_path_offset_m) && query_path_offset_m >= 0,
          "query_path_offset_m must be >= 0");
  require(std::min(room_x, room_y) / 2 - PathMargin(*this) >= 0.5,
          "query_path_offset_m leaves no room for the mapping loops (the room must be at least "
          "2 * (0.5 + box band + offset + 0.3) m wide)");
  try {
    SceneQueryCamera(*this);
  } catch (const std::invalid_argument& e) {
    require(false, std::string("query camera: ") + e.what());
  }
}

Camera SceneQueryCamera(const SceneGeneratorOptions& options) {
  Camera camera;
  if (!CameraModelFromName(options.query_model, &camera.model)) {
    throw std::invalid_argument("SceneGeneratorOptions: unknown query_model '" +
                                options.query_model + "'");
  }
  camera.width = options.width;
  camera.height = options.height;
  const double f = options.query_focal > 0 ? options.query_focal : options.focal;
  const double cx = (options.width - 1) / 2.0, cy = (options.height - 1) / 2.0;
  const bool one_focal =
      CameraModelNumParams(camera.model) == 3 + static_cast<int>(options.query_distortion.size());
  camera.params = one_focal ? std::vector<double>{f, cx, cy} : std::vector<double>{f, f, cx, cy};
  camera.params.insert(camera.params.end(), options.query_distortion.begin(),
                       options.query_distortion.end());
  camera.Check();
  return camera;
}

namespace {

// The mapping loops, then the query paths, from the layout's path stream.
void MakePaths(const SceneGeneratorOptions& options, std::vector<LoopPath>* loops,
               std::vector<QueryPath>* queries) {
  Rng path_rng(LayoutSeed(options), kStreamPaths);
  const double margin = PathMargin(options);
  const double inner_x = options.room_x / 2 - margin, inner_y = options.room_y / 2 - margin;
  loops->assign(options.num_db_sequences, LoopPath());
  for (int i = 0; i < options.num_db_sequences; ++i) {
    LoopPath& l = (*loops)[i];
    // Loops at different radii, so mapping sequences see the walls from different distances.
    const double fraction = std::clamp(
        0.45 + 0.5 * (i + 0.5) / options.num_db_sequences + path_rng.Uniform(-0.05, 0.05), 0.3,
        1.0);
    l.rx = fraction * inner_x / 1.06;  // the wobble adds up to 6 %
    l.ry = fraction * inner_y / 1.06;
    l.phase = path_rng.Uniform(0, 2 * kPi);
    l.direction = i % 2 == 0 ? 1 : -1;
    l.yaw_offset = ((i % 3) - 1) * 15.0 * kDeg + path_rng.Uniform(-5, 5) * kDeg;
    l.yaw_amplitude = path_rng.Uniform(20, 35) * kDeg;
    l.yaw_frequency = 2 + i % 2;
    l.yaw_phase = path_rng.Uniform(0, 2 * kPi);
    l.pitch_phase = path_rng.Uniform(0, 2 * kPi);
    l.roll_phase = path_rng.Uniform(0, 2 * kPi);
    l.height_phase = path_rng.Uniform(0, 2 * kPi);
    l.wobble_phase = path_rng.Uniform(0, 2 * kPi);
  }
  queries->assign(options.num_query_sequences, QueryPath());
  for (int q = 0; q < options.num_query_sequences; ++q) {
    QueryPath& p = (*queries)[q];
    p.reference = q % options.num_db_sequences;
    p.start = path_rng.Uniform(0, 2 * kPi);
    p.span = path_rng.Uniform(0.6, 0.9) * 2 * kPi * (*loops)[p.reference].direction;
    if (options.query_path_offset_m > 0) {
      // Outside the outermost loop, so that no other mapping camera is nearer, and the
      // other way round it.
      p.reference = static_cast<int>(
          std::max_element(loops->begin(), loops->end(),
                           [](const LoopPath& a, const LoopPath& b) { return a.rx < b.rx; }) -
          loops->begin());
      p.span = -std::abs(p.span) * (*loops)[p.reference].direction;
    }
    p.offset_sign = path_rng.Chance(0.5) ? 1 : -1;
    p.offset_phase = path_rng.Uniform(0, 2 * kPi);
    p.yaw_bias = path_rng.Uniform(-8, 8) * kDeg;
    p.yaw_phase = path_rng.Uniform(0, 2 * kPi);
    p.pitch_phase = path_rng.Uniform(0, 2 * kPi);
    p.height_phase = path_rng.Uniform(0, 2 * kPi);
  }
}

// Every frame's pose along the paths, per sequence; false if a camera runs into a box.
bool MakePoses(const SceneGeneratorOptions& options, const Scene& scene,
               std::vector<std::vector<CameraPose>>* db_poses,
               std::vector<std::vector<CameraPose>>* query_poses, std::string* error) {
  std::vector<LoopPath> loops;
  std::vector<QueryPath> queries;
  MakePaths(options, &loops, &queries);
  db_poses->assign(options.num_db_sequences, {});
  for (int i = 0; i < options.num_db_sequences; ++i) {
    const LoopPath& l = loops[i];
    for (int j = 0; j < options.db_frames_per_sequence; ++j) {
      const double theta = l.phase + l.direction * 2 * kPi * j / options.db_frames_per_sequence;
      (*db_poses)[i].push_back(MappingPose(options, l, theta));
    }
  }
  query_poses->assign(options.num_query_sequences, {});
  for (int q = 0; q < options.num_query_sequences; ++q) {
    const QueryPath& p = queries[q];
    const int n = options.query_frames_per_sequence;
    for (int j = 0; j < n; ++j) {
      const double theta = p.start + p.span * j / std::max(1, n - 1);
      (*query_poses)[q].push_back(QueryPose(options, loops[p.reference], p, theta));
    }
  }
  for (const auto* set : {db_poses, query_poses}) {
    for (const auto& seq : *set) {
      for (const CameraPose& pose : seq) {
        if (InsideAnyBox(scene, pose.centre, 0.2)) {
          if (error) *error = "internal error: a camera path runs into a box";
          return false;
        }
      }
    }
  }
  return true;
}

// Hard queries: an exact share of all query frames, chosen at random.
std::vector<Condition> QueryConditions(const SceneGeneratorOptions& options) {
  const int total_queries = options.num_query_sequences * options.query_frames_per_sequence;
  std::vector<Condition> conditions(total_queries, Condition::kDay);
  Rng hard_rng(options.seed, kStreamHard);
  std::vector<int> order(total_queries);
  for (int i = 0; i < total_queries; ++i) order[i] = i;
  for (int i = total_queries - 1; i > 0; --i) std::swap(order[i], order[hard_rng.Int(i + 1)]);
  const int num_hard = static_cast<int>(std::lround(options.hard_query_fraction * total_queries));
  for (int i = 0; i < num_hard; ++i) {
    conditions[order[i]] = hard_rng.Chance(0.5) ? Condition::kNight : Condition::kBlur;
  }
  return conditions;
}

// intrinsics.txt and the train and test splits.
bool WriteMetadata(const SceneGeneratorOptions& options, const std::string& out_dir,
                   std::string* error) {
  char line[512];
  std::snprintf(line, sizeof(line),
                "# width height fx fy cx cy (pinhole, no distortion)\n%d %d %.6f %.6f %.6f %.6f\n",
                options.width, options.height, options.focal, options.focal,
                (options.width - 1) / 2.0, (options.height - 1) / 2.0);
  std::string train_split, test_split;
  for (int i = 0; i < options.num_db_sequences; ++i) {
    train_split += "sequence" + std::to_string(i + 1) + "\n";
  }
  for (int q = 0; q < options.num_query_sequences; ++q) {
    test_split += "sequence" + std::to_string(options.num_db_sequences + q + 1) + "\n";
  }
  return WriteFileAtomically(JoinPath(out_dir, "intrinsics.txt"), line, error) &&
         WriteFileAtomically(JoinPath(out_dir, "TrainSplit.txt"), train_split, error) &&
         WriteFileAtomically(JoinPath(out_dir, "TestSplit.txt"), test_split, error);
}

// Renders and writes the mapping sequences (with depth), counting frames on from
// *frame_counter, each frame with its own random stream.
bool WriteMappingFrames(const SceneGeneratorOptions& options, const Scene& scene,
                        const std::vector<std::vector<CameraPose>>& db_poses,
                        const std::string& out_dir, uint64_t* frame_counter, std::string* error) {
  const RayTable mapping_rays(Camera::Pinhole(options.width, options.height, options.focal,
                                              options.focal, (options.width - 1) / 2.0,
                                              (options.height - 1) / 2.0));
  for (int i = 0; i < options.num_db_sequences; ++i) {
    const std::string dir = JoinPath(out_dir, SequenceDir(i + 1));
    if (!PrepareSequenceDir(dir, error)) return false;
    for (int j = 0; j < options.db_frames_per_sequence; ++j) {
      Rng frame_rng(options.seed, kStreamFrame + (*frame_counter)++);
      const Frame frame = Render(scene, mapping_rays, db_poses[i][j]);
      const cv::Mat image = ApplyCamera(frame.color, Condition::kMapping, &frame_rng);
      if (!WriteFrame(dir, j, options, db_poses[i][j], frame, image, true, error)) return false;
    }
  }
  return true;
}

// Renders and writes the query sequences (no depth, as in the shared benchmark datasets),
// then queries.txt and the hloc query list.
bool WriteQueryFrames(const SceneGeneratorOptions& options, const Scene& scene,
                      const Camera& query_camera,
                      const std::vector<std::vector<CameraPose>>& db_poses,
                      const std::vector<std::vector<CameraPose>>& query_poses,
                      const std::string& out_dir, uint64_t* frame_counter, std::string* error) {
  const std::vector<Condition> conditions = QueryConditions(options);
  const RayTable query_rays(query_camera);
  char line[512];
  std::string query_params;
  for (double p : query_camera.params) {
    std::snprintf(line, sizeof(line), " %.17g", p);
    query_params += line;
  }
  std::string queries_txt = "# frame condition distance_to_nearest_mapping_camera_m\n";
  std::string query_list = "# hloc query list: image MODEL width height params\n";
  for (int q = 0; q < options.num_query_sequences; ++q) {
    const int sequence = options.num_db_sequences + q + 1;
    const std::string dir = JoinPath(out_dir, SequenceDir(sequence));
    if (!PrepareSequenceDir(dir, error)) return false;
    for (int j = 0; j < options.query_frames_per_sequence; ++j) {
      const CameraPose& pose = query_poses[q][j];
      const Condition condition = conditions[q * options.query_frames_per_sequence + j];
      Rng frame_rng(options.seed, kStreamFrame + (*frame_counter)++);
      const Frame frame = Render(scene, query_rays, pose);
      const cv::Mat image = ApplyCamera(frame.color, condition, &frame_rng);
      if (!WriteFrame(dir, j, options, pose, frame, image, false, error)) return false;
      double nearest = 1e30;
      for (const auto& seq : db_poses) {
        for (const CameraPose& db : seq)
          nearest = std::min(nearest, (db.centre - pose.centre).norm());
      }
      std::snprintf(line, sizeof(line), "%s/frame-%06d %s %.3f\n", SequenceDir(sequence).c_str(), j,
                    ConditionName(condition), nearest);
      queries_txt += line;
      std::snprintf(line, sizeof(line), "%s/frame-%06d.color.jpg %s %d %d",
                    SequenceDir(sequence).c_str(), j, CameraModelName(query_camera.model).c_str(),
                    query_camera.width, query_camera.height);
      query_list += std::string(line) + query_params + "\n";
    }
  }
  return WriteFileAtomically(JoinPath(out_dir, "queries.txt"), queries_txt, error) &&
         WriteFileAtomically(JoinPath(out_dir, "queries_with_intrinsics.txt"), query_list, error);
}

}  // namespace

bool GenerateScene(const SceneGeneratorOptions& options, const std::string& out_dir,
                   std::string* error) {
  Camera query_camera;
  try {
    options.Check();
    query_camera = SceneQueryCamera(options);
  } catch (const std::invalid_argument& e) {
    if (error) *error = e.what();
    return false;
  }
  if (!MakeDirectories(out_dir, error)) return false;

  const Scene scene = MakeScene(options);
  std::vector<std::vector<CameraPose>> db_poses, query_poses;
  if (!MakePoses(options, scene, &db_poses, &query_poses, error) ||
      !WriteMetadata(options, out_dir, error)) {
    return false;
  }
  uint64_t frame_counter = 0;
  return WriteMappingFrames(options, scene, db_poses, out_dir, &frame_counter, error) &&
         WriteQueryFrames(options, scene, query_camera, db_poses, query_poses, out_dir,
                          &frame_counter, error);
}

}  // namespace air_hloc
