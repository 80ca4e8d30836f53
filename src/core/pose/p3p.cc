// Lambda Twist P3P (Persson & Nordberg, ECCV 2018), written from the paper's derivation:
// the three distance constraints |l_i y_i - l_j y_j|^2 = a_ij are quadrics in the depth
// vector l. Eliminating the a_ij gives two homogeneous conics l' D1 l = l' D2 l = 0; the
// pencil D1 + g D2 holds a degenerate member (a real line pair) whose lines carry every
// solution, so a cubic in g, one 3x3 eigen problem and a quadratic per line give all
// depths. The depths are then polished by Newton's method and the pose read off linearly.
#include "air_hloc/pose/p3p.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace air_hloc {
namespace {

// Real roots of a x^2 + b x + c in the numerically stable form; returns how many.
int SolveQuadratic(double a, double b, double c, double roots[2]) {
  if (a == 0) {
    if (b == 0) return 0;
    roots[0] = -c / b;
    return 1;
  }
  double disc = b * b - 4 * a * c;
  const double scale = b * b + std::abs(4 * a * c);
  if (disc < 0) {
    // A double root perturbed by rounding: keep it.
    if (disc > -1e-12 * scale) {
      disc = 0;
    } else {
      return 0;
    }
  }
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  if (q == 0) {  // b == 0 and c == 0
    roots[0] = 0;
    return 1;
  }
  roots[0] = q / a;
  roots[1] = c / q;
  return 2;
}

// Real roots of x^3 + a x^2 + b x + c (trigonometric / Cardano form), Newton-polished.
int SolveMonicCubic(double a, double b, double c, double roots[3]) {
  const double a3 = a / 3.0;
  const double p = b - a * a3;
  const double q = 2.0 * a3 * a3 * a3 - a3 * b + c;
  const double disc = 0.25 * q * q + p * p * p / 27.0;
  int n;
  if (disc > 0 || p >= 0) {
    const double s = std::sqrt(std::max(disc, 0.0));
    roots[0] = std::cbrt(-0.5 * q + s) + std::cbrt(-0.5 * q - s) - a3;
    n = 1;
  } else {
    const double r = 2.0 * std::sqrt(-p / 3.0);
    const double cos_arg = std::clamp(3.0 * q / (p * r), -1.0, 1.0);
    const double phi = std::acos(cos_arg) / 3.0;
    for (int k = 0; k < 3; ++k) roots[k] = r * std::cos(phi - 2.0 * M_PI * k / 3.0) - a3;
    n = 3;
  }
  for (int k = 0; k < n; ++k) {
    double x = roots[k];
    for (int it = 0; it < 3; ++it) {
      const double f = ((x + a) * x + b) * x + c;
      const double df = (3.0 * x + 2.0 * a) * x + b;
      if (df == 0) break;
      x -= f / df;
    }
    if (std::isfinite(x)) roots[k] = x;
  }
  return n;
}

// Cofactor matrix (transpose of the adjugate); equal to the adjugate for symmetric input.
Eigen::Matrix3d Cofactor(const Eigen::Matrix3d& m) {
  Eigen::Matrix3d c;
  c.col(0) = m.col(1).cross(m.col(2));
  c.col(1) = m.col(2).cross(m.col(0));
  c.col(2) = m.col(0).cross(m.col(1));
  return c;
}

// Unit null vector of a rank-2 3x3 matrix: the largest cross product of two rows.
Eigen::Vector3d NullVector(const Eigen::Matrix3d& m) {
  const Eigen::Vector3d c01 = m.row(0).cross(m.row(1)).transpose();
  const Eigen::Vector3d c02 = m.row(0).cross(m.row(2)).transpose();
  const Eigen::Vector3d c12 = m.row(1).cross(m.row(2)).transpose();
  const double n01 = c01.squaredNorm(), n02 = c02.squaredNorm(), n12 = c12.squaredNorm();
  if (n01 >= n02 && n01 >= n12) return c01 / std::sqrt(n01);
  if (n02 >= n12) return c02 / std::sqrt(n02);
  return c12 / std::sqrt(n12);
}

// Newton's method on the three distance equations; a few steps fix most of the
// precision lost in the cubic and the eigen decomposition.
void RefineDepths(const double a[3], const double b[3], Eigen::Vector3d* lambda) {
  // Equation k couples depths (i, j) with (0,1), (0,2), (1,2).
  static constexpr int kI[3] = {0, 0, 1};
  static constexpr int kJ[3] = {1, 2, 2};
  Eigen::Vector3d& l = *lambda;
  for (int it = 0; it < 5; ++it) {
    Eigen::Vector3d f;
    Eigen::Matrix3d jac = Eigen::Matrix3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const double li = l[kI[k]], lj = l[kJ[k]];
      f[k] = li * li + lj * lj - 2.0 * b[k] * li * lj - a[k];
      jac(k, kI[k]) = 2.0 * (li - b[k] * lj);
      jac(k, kJ[k]) = 2.0 * (lj - b[k] * li);
    }
    if (f.lpNorm<Eigen::Infinity>() < 1e-15 * (a[0] + a[1] + a[2])) break;
    const double det = jac.determinant();
    if (!(std::abs(det) > 1e-30)) break;
    const Eigen::Vector3d step = Cofactor(jac).transpose() * f / det;
    if (!step.allFinite()) break;
    l -= step;
  }
}

// The degenerate members of the pencil D1 + g D2: the roots g of
// det(D1 + g D2) = c3 g^3 + c2 g^2 + c1 g + c0, and g = infinity (D0 = D2) when det D2
// vanishes. Returns how many (at most 4).
int DegeneratePencilMembers(const Eigen::Matrix3d& d1, const Eigen::Matrix3d& d2,
                            Eigen::Matrix3d candidates[4], double gammas[4]) {
  const Eigen::Matrix3d cof1 = Cofactor(d1), cof2 = Cofactor(d2);
  const double c3 = d2.col(0).dot(cof2.col(0));
  const double c2 = (cof2.array() * d1.array()).sum();
  const double c1 = (cof1.array() * d2.array()).sum();
  const double c0 = d1.col(0).dot(cof1.col(0));

  int num_candidates = 0;
  const double cmax = std::max({std::abs(c2), std::abs(c1), std::abs(c0)});
  double roots[3];
  if (std::abs(c3) > 1e-12 * cmax) {
    const int n = SolveMonicCubic(c2 / c3, c1 / c3, c0 / c3, roots);
    for (int k = 0; k < n; ++k) {
      candidates[num_candidates] = d1 + roots[k] * d2;
      gammas[num_candidates++] = roots[k];
    }
  } else {
    const int n = SolveQuadratic(c2, c1, c0, roots);
    for (int k = 0; k < n; ++k) {
      candidates[num_candidates] = d1 + roots[k] * d2;
      gammas[num_candidates++] = roots[k];
    }
    candidates[num_candidates] = d2;
    gammas[num_candidates++] = std::numeric_limits<double>::infinity();
  }
  return num_candidates;
}

// A real line pair needs eigenvalues of opposite sign: the sum of the principal minors
// (their product) must be negative. The index of the best separated pair, with its trace
// and sum of principal minors; -1 when none is.
int ChooseLinePair(const Eigen::Matrix3d candidates[4], int num_candidates, double* trace,
                   double* minors_out) {
  int best = -1;
  double best_score = 0;
  for (int k = 0; k < num_candidates; ++k) {
    const Eigen::Matrix3d& m = candidates[k];
    const double minors = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0) + m(0, 0) * m(2, 2) -
                          m(0, 2) * m(2, 0) + m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
    const double norm2 = m.squaredNorm();
    if (!(norm2 > 0)) continue;
    const double score = -minors / norm2;
    if (score > best_score) {
      best_score = score;
      best = k;
      *trace = m.trace();
      *minors_out = minors;
    }
  }
  if (best < 0 || best_score < 1e-10) return -1;
  return best;
}

// Directions v in the plane with unit normal u on the conic v' dq v = 0; returns how many.
int ConicDirectionsInPlane(const Eigen::Vector3d& u, const Eigen::Matrix3d& dq,
                           Eigen::Vector3d dirs[2]) {
  int axis;
  u.cwiseAbs().minCoeff(&axis);
  const Eigen::Vector3d b1 = u.cross(Eigen::Vector3d::Unit(axis)).normalized();
  const Eigen::Vector3d b2 = u.cross(b1);
  const double q00 = b1.dot(dq * b1), q01 = b1.dot(dq * b2), q11 = b2.dot(dq * b2);
  // q00 al^2 + 2 q01 al be + q11 be^2 = 0, solved for the better-conditioned ratio.
  int num_dirs = 0;
  double ratios[2];
  if (std::abs(q00) >= std::abs(q11)) {
    if (q00 == 0) return 0;
    const int n = SolveQuadratic(q00, 2.0 * q01, q11, ratios);
    for (int k = 0; k < n; ++k) dirs[num_dirs++] = ratios[k] * b1 + b2;
  } else {
    const int n = SolveQuadratic(q11, 2.0 * q01, q00, ratios);
    for (int k = 0; k < n; ++k) dirs[num_dirs++] = b1 + ratios[k] * b2;
  }
  return num_dirs;
}

// The positive depth vector along direction v, scaled from the sum of the three
// constraints (well conditioned, always positive) and Newton-polished; false if none.
bool DepthsAlong(const Eigen::Vector3d& v, const double a[3], const double b[3],
                 const Eigen::Vector3d y[3], Eigen::Vector3d* lambda) {
  const double denom = (v[0] * y[0] - v[1] * y[1]).squaredNorm() +
                       (v[0] * y[0] - v[2] * y[2]).squaredNorm() +
                       (v[1] * y[1] - v[2] * y[2]).squaredNorm();
  if (!(denom > 0)) return false;
  *lambda = std::sqrt((a[0] + a[1] + a[2]) / denom) * v;
  if (lambda->sum() < 0) *lambda = -*lambda;
  if (!(lambda->minCoeff() > 0)) return false;
  RefineDepths(a, b, lambda);
  return lambda->minCoeff() > 0 && lambda->allFinite();
}

// Every distinct depth vector on the planes of the line pair d0 (trace and sum of principal
// minors given); returns how many (at most 4).
int DepthsOnLinePair(const Eigen::Matrix3d& d0, double trace, double minors,
                     const Eigen::Matrix3d& dq, const double a[3], const double b[3],
                     const Eigen::Vector3d y[3], Eigen::Vector3d found[4]) {
  const double half_trace = 0.5 * trace;
  const double root = std::sqrt(half_trace * half_trace - minors);
  const double sigma1 = half_trace + root;  // > 0
  const double sigma2 = half_trace - root;  // < 0
  const Eigen::Vector3d e1 = NullVector(d0 - sigma1 * Eigen::Matrix3d::Identity());
  const Eigen::Vector3d e2 = NullVector(d0 - sigma2 * Eigen::Matrix3d::Identity());
  const double s1 = std::sqrt(sigma1), s2 = std::sqrt(-sigma2);

  int num_found = 0;
  for (int sign = -1; sign <= 1; sign += 2) {
    // Plane s1 (e1.l) = -sign s2 (e2.l), i.e. normal u = s1 e1 + sign s2 e2.
    const Eigen::Vector3d u = (s1 * e1 + sign * s2 * e2).normalized();
    Eigen::Vector3d dirs[2];
    const int num_dirs = ConicDirectionsInPlane(u, dq, dirs);
    for (int k = 0; k < num_dirs; ++k) {
      Eigen::Vector3d lambda;
      if (!DepthsAlong(dirs[k], a, b, y, &lambda)) continue;
      bool duplicate = false;
      for (int j = 0; j < num_found; ++j) {
        if ((found[j] - lambda).norm() < 1e-9 * lambda.norm()) duplicate = true;
      }
      if (duplicate) continue;
      found[num_found++] = lambda;
    }
  }
  return num_found;
}

// The pose from the depths of the three points: the camera triangle against the world
// triangle's inverse frame xw_inv, and the centroids. False if not finite.
bool PoseFromDepths(const Eigen::Vector3d& depths, const Eigen::Vector3d y[3],
                    const Eigen::Vector3d points[3], const Eigen::Matrix3d& xw_inv,
                    Rigid3d* cam_from_world) {
  const Eigen::Vector3d p0 = depths[0] * y[0];
  const Eigen::Vector3d p1 = depths[1] * y[1];
  const Eigen::Vector3d p2 = depths[2] * y[2];
  Eigen::Matrix3d yc;
  yc << p0 - p1, p0 - p2, (p0 - p1).cross(p0 - p2);
  const Eigen::Matrix3d rot = yc * xw_inv;
  const Eigen::Quaterniond q = Eigen::Quaterniond(rot).normalized();
  const Eigen::Vector3d t = (p0 + p1 + p2) / 3.0 - q * ((points[0] + points[1] + points[2]) / 3.0);
  if (!q.coeffs().allFinite() || !t.allFinite()) return false;
  *cam_from_world = Rigid3d(q, t);
  return true;
}

}  // namespace

int SolveP3P(const Eigen::Vector3d bearings[3], const Eigen::Vector3d points[3],
             std::vector<Rigid3d>* cam_from_world) {
  cam_from_world->clear();
  Eigen::Vector3d y[3];
  for (int i = 0; i < 3; ++i) {
    const double n = bearings[i].norm();
    if (!(n > 0) || !std::isfinite(n)) return 0;
    y[i] = bearings[i] / n;
  }
  // Order of pairs: (0,1), (0,2), (1,2).
  const Eigen::Vector3d d01 = points[0] - points[1];
  const Eigen::Vector3d d02 = points[0] - points[2];
  const Eigen::Vector3d d12 = points[1] - points[2];
  const double a[3] = {d01.squaredNorm(), d02.squaredNorm(), d12.squaredNorm()};
  const double b[3] = {y[0].dot(y[1]), y[0].dot(y[2]), y[1].dot(y[2])};

  // World triangle frame for the final linear rotation recovery; collinear points fail.
  Eigen::Matrix3d xw;
  xw << d01, d02, d01.cross(d02);
  const double xw_det = xw.determinant();
  if (!(std::abs(xw_det) > 1e-12 * std::pow(a[0] + a[1] + a[2], 2)) || !std::isfinite(xw_det)) {
    return 0;
  }
  const Eigen::Matrix3d xw_inv = Cofactor(xw).transpose() / xw_det;

  // Homogeneous conics from pairs of distance constraints l' Mij l = aij, divided by a12 so
  // that they do not depend on the scene scale: D1 = M01 - (a01/a12) M12,
  // D2 = M02 - (a02/a12) M12.
  const double r1 = a[0] / a[2], r2 = a[1] / a[2];
  Eigen::Matrix3d d1, d2;
  d1 << 1.0, -b[0], 0.0,           //
      -b[0], 1.0 - r1, r1 * b[2],  //
      0.0, r1 * b[2], -r1;
  d2 << 1.0, 0.0, -b[1],    //
      0.0, -r2, r2 * b[2],  //
      -b[1], r2 * b[2], 1.0 - r2;

  Eigen::Matrix3d candidates[4];
  double gammas[4];
  const int num_candidates = DegeneratePencilMembers(d1, d2, candidates, gammas);
  double trace = 0, minors = 0;
  const int best = ChooseLinePair(candidates, num_candidates, &trace, &minors);
  if (best < 0) return 0;
  // On the planes of D0 the other pencil members agree up to scale (D1 = -g D2 there), so
  // intersect with the larger one.
  const Eigen::Matrix3d& dq = std::abs(gammas[best]) <= 1.0 ? d2 : d1;
  Eigen::Vector3d found[4];
  const int num_found = DepthsOnLinePair(candidates[best], trace, minors, dq, a, b, y, found);

  for (int k = 0; k < num_found; ++k) {
    Rigid3d pose;
    if (PoseFromDepths(found[k], y, points, xw_inv, &pose)) cam_from_world->push_back(pose);
  }
  return static_cast<int>(cam_from_world->size());
}

}  // namespace air_hloc
