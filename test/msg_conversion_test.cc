#include "air_hloc/ros/msg_conversion.h"

#include <gtest/gtest.h>
#include <sensor_msgs/image_encodings.h>

#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <vector>

#include "air_hloc/geometry/pose_covariance.h"

namespace air_hloc {
namespace {

Rigid3d RandomRigid(std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  q.normalize();
  return Rigid3d(q, Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 3);
}

void ExpectNear(const Rigid3d& a, const Rigid3d& b, double tol = 1e-12) {
  EXPECT_LT((a.translation - b.translation).norm(), tol);
  EXPECT_LT(a.rotation.angularDistance(b.rotation), 1e-9);
}

TEST(MsgConversion, PoseRoundTripAndMeaning) {
  std::mt19937 rng(3);
  for (int i = 0; i < 20; ++i) {
    const Rigid3d a_from_b = RandomRigid(&rng);
    const geometry_msgs::Pose pose = ToPoseMsg(a_from_b);
    // The pose of b in a: its position is where b's origin lands in a.
    const Eigen::Vector3d origin = a_from_b * Eigen::Vector3d::Zero();
    EXPECT_NEAR(pose.position.x, origin.x(), 1e-12);
    EXPECT_NEAR(pose.position.y, origin.y(), 1e-12);
    EXPECT_NEAR(pose.position.z, origin.z(), 1e-12);
    ExpectNear(FromPoseMsg(pose), a_from_b);
    ExpectNear(FromTransformMsg(ToTransformMsg(a_from_b)), a_from_b);
  }
}

TEST(MsgConversion, UnnormalisedQuaternionIsNormalised) {
  geometry_msgs::Pose pose;
  pose.orientation.w = 2;  // identity, scaled
  EXPECT_LT(FromPoseMsg(pose).rotation.angularDistance(Eigen::Quaterniond::Identity()), 1e-12);
  geometry_msgs::Pose zero;  // all-zero quaternion: identity rather than NaNs
  zero.orientation.w = 0;
  EXPECT_TRUE(FromPoseMsg(zero).rotation.coeffs().allFinite());
}

TEST(MsgConversion, CovarianceBlocksSwapToRosOrder) {
  // Core order: [rx, ry, rz, cx, cy, cz]. Distinct, non-symmetric entries make every
  // misplacement visible: core(i, j) = 10 i + j.
  Matrix6d core;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) core(i, j) = 10 * i + j;
  }
  const RosCovariance ros = CovarianceToRos(core);
  // ROS order: [x, y, z, rx, ry, rz], row-major.
  EXPECT_EQ(ros[0 * 6 + 0], core(3, 3));  // var(x)
  EXPECT_EQ(ros[0 * 6 + 1], core(3, 4));  // cov(x, y)
  EXPECT_EQ(ros[2 * 6 + 2], core(5, 5));  // var(z)
  EXPECT_EQ(ros[3 * 6 + 3], core(0, 0));  // var(rot x)
  EXPECT_EQ(ros[5 * 6 + 4], core(2, 1));  // cov(rot z, rot y)
  EXPECT_EQ(ros[0 * 6 + 3], core(3, 0));  // cov(x, rot x): upper-right block
  EXPECT_EQ(ros[3 * 6 + 0], core(0, 3));  // cov(rot x, x): lower-left block
  EXPECT_EQ(ros[1 * 6 + 5], core(4, 2));  // cov(y, rot z)
  EXPECT_EQ(ros[4 * 6 + 2], core(1, 5));  // cov(rot y, z)
  EXPECT_EQ(CovarianceFromRos(ros), core);
}

TEST(MsgConversion, PoseWithCovarianceIsMapFromCamera) {
  LocaliseResult result;
  result.status = LocaliseStatus::kLocalised;
  std::mt19937 rng(5);
  result.pose.cam_from_world = RandomRigid(&rng);
  result.pose.covariance = Matrix6d::Identity();
  result.pose.covariance(0, 0) = 1e-4;  // rotation about world x
  result.pose.covariance(3, 3) = 4e-4;  // camera centre x
  const geometry_msgs::PoseWithCovariance p = ToPoseWithCovariance(result);
  const Eigen::Vector3d c = ProjectionCenter(result.pose.cam_from_world);
  EXPECT_NEAR(p.pose.position.x, c.x(), 1e-9);
  EXPECT_NEAR(p.pose.position.y, c.y(), 1e-9);
  EXPECT_NEAR(p.pose.position.z, c.z(), 1e-9);
  EXPECT_DOUBLE_EQ(p.covariance[0], 4e-4);
  EXPECT_DOUBLE_EQ(p.covariance[3 * 6 + 3], 1e-4);
}

TEST(MsgConversion, ZeroCovarianceGoesOutAsUnknownNeverAsZeros) {
  LocaliseResult result;
  result.status = LocaliseStatus::kLocalised;  // a pose whose covariance was not computed
                                               // (compute_covariance off)
  const air_hloc::LocalisationResult msg = ToResultMsg(result, std_msgs::Header(), 0);
  EXPECT_FALSE(msg.covariance_valid);
  const Matrix6d published = CovarianceFromRos(msg.pose.covariance);
  EXPECT_TRUE(published.isApprox(UnknownCovariance()));
  EXPECT_TRUE(IsUsableCovariance(published));  // positive definite, so no perfect measurement
  EXPECT_DOUBLE_EQ(msg.pose.covariance[0], kUnknownPositionSigma * kUnknownPositionSigma);
  EXPECT_DOUBLE_EQ(msg.pose.covariance[35], kUnknownRotationSigma * kUnknownRotationSigma);
  result.pose.covariance = Matrix6d::Identity() * 1e-6;
  EXPECT_TRUE(ToResultMsg(result, std_msgs::Header(), 0).covariance_valid);
  // Not localised: no pose, and the unknown covariance too.
  result.status = LocaliseStatus::kNotLocalised;
  const air_hloc::LocalisationResult failed = ToResultMsg(result, std_msgs::Header(), 0);
  EXPECT_FALSE(failed.covariance_valid);
  EXPECT_TRUE(CovarianceFromRos(failed.pose.covariance).isApprox(UnknownCovariance()));
}

sensor_msgs::CameraInfo Info(int w, int h, const std::string& model, std::vector<double> d) {
  sensor_msgs::CameraInfo info;
  info.header.frame_id = "cam_optical";
  info.width = w;
  info.height = h;
  info.K = {500, 0, 319.5, 0, 510, 239.5, 0, 0, 1};
  info.distortion_model = model;
  info.D = std::move(d);
  return info;
}

TEST(MsgConversion, CameraInfoPinhole) {
  Camera camera;
  std::string error;
  ASSERT_TRUE(CameraFromCameraInfo(Info(640, 480, "plumb_bob", {0, 0, 0, 0, 0}), &camera, &error))
      << error;
  EXPECT_EQ(camera.model, CameraModel::kPinhole);
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_EQ(camera.params, (std::vector<double>{500, 510, 319.5, 239.5}));
  // No distortion model at all (a synthetic camera) is pinhole too.
  ASSERT_TRUE(CameraFromCameraInfo(Info(640, 480, "", {}), &camera, &error)) << error;
  EXPECT_EQ(camera.model, CameraModel::kPinhole);
}

TEST(MsgConversion, CameraInfoPlumbBobToOpenCv) {
  Camera camera;
  std::string error;
  ASSERT_TRUE(CameraFromCameraInfo(Info(640, 480, "plumb_bob", {-0.1, 0.02, 0.001, -0.002, 0}),
                                   &camera, &error))
      << error;
  EXPECT_EQ(camera.model, CameraModel::kOpenCV);
  EXPECT_EQ(camera.params,
            (std::vector<double>{500, 510, 319.5, 239.5, -0.1, 0.02, 0.001, -0.002}));
  // The distortion is applied: a point off-centre moves and comes back.
  const Eigen::Vector2d pixel(600, 50);
  const Eigen::Vector2d normalized = camera.ImageToNormalized(pixel);
  EXPECT_GT((normalized - Eigen::Vector2d((600 - 319.5) / 500, (50 - 239.5) / 510)).norm(), 1e-3);
  EXPECT_LT((camera.NormalizedToImage(normalized) - pixel).norm(), 1e-6);
  // And back to a CameraInfo.
  const sensor_msgs::CameraInfo info = CameraInfoFromCamera(camera);
  EXPECT_EQ(info.distortion_model, "plumb_bob");
  ASSERT_EQ(info.D.size(), 5u);
  EXPECT_DOUBLE_EQ(info.D[0], -0.1);
  EXPECT_DOUBLE_EQ(info.D[3], -0.002);
  EXPECT_DOUBLE_EQ(info.K[4], 510);
  Camera again;
  ASSERT_TRUE(CameraFromCameraInfo(info, &again, &error)) << error;
  EXPECT_EQ(again.params, camera.params);
}

// Converts, checks the model and parameters, that the distortion acts (a pixel off-centre
// moves and comes back), and that CameraInfoFromCamera gives the same camera again.
void ExpectCameraInfoModel(const sensor_msgs::CameraInfo& info, CameraModel model,
                           const std::vector<double>& params, const std::string& ros_model) {
  SCOPED_TRACE(info.distortion_model);
  Camera camera;
  std::string error;
  ASSERT_TRUE(CameraFromCameraInfo(info, &camera, &error)) << error;
  EXPECT_EQ(camera.model, model);
  EXPECT_EQ(camera.params, params);
  const Eigen::Vector2d pixel(600, 50);
  const Eigen::Vector2d normalized = camera.ImageToNormalized(pixel);
  ASSERT_TRUE(normalized.allFinite());
  EXPECT_GT((normalized - Eigen::Vector2d((600 - 319.5) / 500, (50 - 239.5) / 510)).norm(), 1e-3);
  EXPECT_LT((camera.NormalizedToImage(normalized) - pixel).norm(), 1e-6);
  const sensor_msgs::CameraInfo back = CameraInfoFromCamera(camera);
  EXPECT_EQ(back.distortion_model, ros_model);
  Camera again;
  ASSERT_TRUE(CameraFromCameraInfo(back, &again, &error)) << error;
  EXPECT_EQ(again.model, camera.model);
  EXPECT_EQ(again.params, camera.params);
}

TEST(MsgConversion, CameraInfoEveryRosModel) {
  // plumb_bob with k3, as most calibrations have it.
  ExpectCameraInfoModel(
      Info(640, 480, "plumb_bob", {-0.28, 0.07, 0.001, -0.002, 0.01}), CameraModel::kFullOpenCV,
      {500, 510, 319.5, 239.5, -0.28, 0.07, 0.001, -0.002, 0.01, 0, 0, 0}, "plumb_bob");
  // rational_polynomial (k1, k2, p1, p2, k3, k4, k5, k6).
  ExpectCameraInfoModel(
      Info(640, 480, "rational_polynomial", {8.53, 3.96, -0.0002, 0.0003, 0.156, 8.89, 6.26, 0.84}),
      CameraModel::kFullOpenCV,
      {500, 510, 319.5, 239.5, 8.53, 3.96, -0.0002, 0.0003, 0.156, 8.89, 6.26, 0.84},
      "rational_polynomial");
  // Some drivers send rational_polynomial with 14 coefficients, the last six zero.
  ExpectCameraInfoModel(
      Info(640, 480, "rational_polynomial", {-0.2, 0.05, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}),
      CameraModel::kOpenCV, {500, 510, 319.5, 239.5, -0.2, 0.05, 0, 0}, "plumb_bob");
  // equidistant (k1-k4): a fisheye, even with zero coefficients.
  ExpectCameraInfoModel(Info(640, 480, "equidistant", {-0.01, 0.04, -0.04, 0.008}),
                        CameraModel::kOpenCVFisheye,
                        {500, 510, 319.5, 239.5, -0.01, 0.04, -0.04, 0.008}, "equidistant");
  ExpectCameraInfoModel(Info(640, 480, "equidistant", {0, 0, 0, 0}), CameraModel::kOpenCVFisheye,
                        {500, 510, 319.5, 239.5, 0, 0, 0, 0}, "equidistant");
}

TEST(MsgConversion, CameraInfoUnsupportedDistortionFailsClearly) {
  Camera camera;
  std::string error;
  EXPECT_FALSE(
      CameraFromCameraInfo(Info(640, 480, "kannala_brandt_8", {0.1, 0, 0, 0}), &camera, &error));
  EXPECT_NE(error.find("kannala_brandt_8"), std::string::npos) << error;
  // Thin-prism terms (OpenCV's s1-s4) are not modelled: named, not dropped.
  EXPECT_FALSE(CameraFromCameraInfo(
      Info(640, 480, "rational_polynomial", {-0.2, 0.05, 0, 0, 0, 0, 0, 0, 0.003, 0, 0, 0}),
      &camera, &error));
  EXPECT_NE(error.find("D[8]"), std::string::npos) << error;
  EXPECT_FALSE(CameraFromCameraInfo(Info(640, 480, "plumb_bob", {-0.1, 0.02, 0, 0, 0.005, 0.1}),
                                    &camera, &error));
  EXPECT_NE(error.find("D[5]"), std::string::npos) << error;
  EXPECT_FALSE(
      CameraFromCameraInfo(Info(640, 480, "equidistant", {0.1, 0, 0, 0, 0.2}), &camera, &error));
  EXPECT_NE(error.find("D[4]"), std::string::npos) << error;
  EXPECT_FALSE(CameraFromCameraInfo(Info(640, 480, "equidistant", {0.1, 0}), &camera, &error));
  EXPECT_NE(error.find("needs 4"), std::string::npos) << error;
  sensor_msgs::CameraInfo uncalibrated = Info(640, 480, "", {});
  uncalibrated.K.assign(0);
  EXPECT_FALSE(CameraFromCameraInfo(uncalibrated, &camera, &error));
  EXPECT_NE(error.find("K"), std::string::npos) << error;
}

TEST(MsgConversion, CameraInfoBinningAndRoi) {
  sensor_msgs::CameraInfo info = Info(640, 480, "plumb_bob", {0, 0, 0, 0, 0});
  info.binning_x = 2;
  info.binning_y = 2;
  info.roi.x_offset = 100;
  info.roi.y_offset = 40;
  info.roi.width = 400;
  info.roi.height = 300;
  Camera camera;
  std::string error;
  ASSERT_TRUE(CameraFromCameraInfo(info, &camera, &error)) << error;
  EXPECT_EQ(camera.width, 200);
  EXPECT_EQ(camera.height, 150);
  EXPECT_DOUBLE_EQ(camera.params[0], 250);
  EXPECT_DOUBLE_EQ(camera.params[1], 255);
  EXPECT_DOUBLE_EQ(camera.params[2], (319.5 - 100) / 2);
  EXPECT_DOUBLE_EQ(camera.params[3], (239.5 - 40) / 2);
}

TEST(MsgConversion, ImageEncodings) {
  std::string error;
  for (const char* ok : {"mono8", "bgr8", "rgb8", "bgra8", "rgba8", "bayer_rggb8", "8UC3"}) {
    EXPECT_TRUE(CheckImageEncoding(ok, &error)) << ok;
  }
  for (const char* bad : {"32FC1", "16UC1", "mono16", "rgb16", "yuv422", "nonsense"}) {
    error.clear();
    EXPECT_FALSE(CheckImageEncoding(bad, &error)) << bad;
    EXPECT_NE(error.find(bad), std::string::npos) << error;
  }
}

TEST(MsgConversion, ImageToMatChecksAndConverts) {
  const Camera camera = Camera::Pinhole(4, 2, 10, 10, 2, 1);
  sensor_msgs::Image rgb;
  rgb.width = 4;
  rgb.height = 2;
  rgb.encoding = sensor_msgs::image_encodings::RGB8;
  rgb.step = 12;
  rgb.data.assign(24, 0);
  rgb.data[0] = 200;  // red of pixel (0, 0)
  cv::Mat mat;
  std::string error;
  ASSERT_TRUE(ImageToMat(rgb, camera, &mat, &error)) << error;
  EXPECT_EQ(mat.type(), CV_8UC3);
  EXPECT_EQ(mat.at<cv::Vec3b>(0, 0)[2], 200);  // bgr8: red is the third channel
  EXPECT_EQ(mat.at<cv::Vec3b>(0, 0)[0], 0);

  sensor_msgs::Image mono = MatToImage(cv::Mat(2, 4, CV_8UC1, cv::Scalar(7)), "cam");
  ASSERT_TRUE(ImageToMat(mono, camera, &mat, &error)) << error;
  EXPECT_EQ(mat.type(), CV_8UC1);
  EXPECT_EQ(mat.at<uint8_t>(1, 3), 7);
  EXPECT_EQ(mono.header.frame_id, "cam");

  sensor_msgs::Image wrong_size = MatToImage(cv::Mat(3, 4, CV_8UC3), "cam");
  EXPECT_FALSE(ImageToMat(wrong_size, camera, &mat, &error));
  EXPECT_NE(error.find("does not match"), std::string::npos) << error;

  sensor_msgs::Image truncated = rgb;
  truncated.data.resize(10);
  EXPECT_FALSE(ImageToMat(truncated, camera, &mat, &error));
  EXPECT_NE(error.find("too short"), std::string::npos) << error;

  sensor_msgs::Image depth = rgb;
  depth.encoding = "32FC1";
  depth.step = 16;
  depth.data.assign(32, 0);
  EXPECT_FALSE(ImageToMat(depth, camera, &mat, &error));
  EXPECT_NE(error.find("32FC1"), std::string::npos) << error;
}

sensor_msgs::Image Bgra(uint32_t width, uint32_t height, uint32_t step, size_t bytes) {
  sensor_msgs::Image image;
  image.width = width;
  image.height = height;
  image.encoding = sensor_msgs::image_encodings::BGRA8;
  image.step = step;
  image.data.assign(bytes, 0);
  return image;
}

TEST(MsgConversion, ImageToMatSizeArithmeticDoesNotWrap) {
  // width * 4 channels = 2^32 + 4 wrapped to 4 in 32 bits, so a 4-byte buffer passed the
  // checks; only OpenCV's own assertion on the step (active in release builds of OpenCV
  // 4.6, not promised) kept the conversion from reading 4 GiB past it. The check is ours.
  const uint32_t width = (1u << 30) + 1;
  const Camera camera = Camera::Pinhole(static_cast<int>(width), 1, 10, 10, 2, 0.5);
  const sensor_msgs::Image image = Bgra(width, 1, 4, 4);
  cv::Mat mat;
  std::string error;
  EXPECT_FALSE(ImageToMat(image, camera, &mat, &error));
  // Rejected by the node's own checks (the side limit here), not by OpenCV's.
  EXPECT_NE(error.find("exceeds"), std::string::npos) << error;
  EXPECT_EQ(error.find("conversion failed"), std::string::npos) << error;
  EXPECT_TRUE(mat.empty());
}

TEST(MsgConversion, ImageToMatNamesTheBadField) {
  const Camera camera = Camera::Pinhole(4, 2, 10, 10, 2, 1);
  const sensor_msgs::Image image = Bgra(4, 2, 16, 32);
  cv::Mat mat;
  std::string error;
  ASSERT_TRUE(ImageToMat(image, camera, &mat, &error)) << error;

  sensor_msgs::Image short_step = image;
  short_step.step = 15;
  EXPECT_FALSE(ImageToMat(short_step, camera, &mat, &error));
  EXPECT_NE(error.find("step 15 is below width x channels"), std::string::npos) << error;

  sensor_msgs::Image short_data = image;
  short_data.data.resize(31);
  EXPECT_FALSE(ImageToMat(short_data, camera, &mat, &error));
  EXPECT_NE(error.find("data"), std::string::npos) << error;

  // step * height above 2^32: the product must not wrap either.
  sensor_msgs::Image huge_step = image;
  huge_step.step = 1u << 31;
  EXPECT_FALSE(ImageToMat(huge_step, camera, &mat, &error));
  EXPECT_NE(error.find("step"), std::string::npos) << error;
}

TEST(MsgConversion, AbsurdImageSizesAreRejected) {
  const int side = kMaxImageSide + 1;
  const Camera camera = Camera::Pinhole(side, 2, 10, 10, 2, 1);
  sensor_msgs::Image image;
  image.width = side;
  image.height = 2;
  image.encoding = sensor_msgs::image_encodings::MONO8;
  image.step = side;
  image.data.assign(static_cast<size_t>(side) * 2, 0);
  cv::Mat mat;
  std::string error;
  EXPECT_FALSE(ImageToMat(image, camera, &mat, &error));
  EXPECT_NE(error.find("width"), std::string::npos) << error;
}

TEST(MsgConversion, CameraInfoWithHugeOrBinnedSizesFailsClearly) {
  // 2^32 - 1 pixels does not fit an int: the cast was undefined.
  for (uint32_t w :
       {std::numeric_limits<uint32_t>::max(), static_cast<uint32_t>(kMaxImageSide) + 1}) {
    sensor_msgs::CameraInfo info = Info(640, 480, "plumb_bob", {0, 0, 0, 0, 0});
    info.width = w;
    Camera camera;
    std::string error;
    EXPECT_FALSE(CameraFromCameraInfo(info, &camera, &error)) << w;
    EXPECT_NE(error.find("width"), std::string::npos) << error;
  }
  sensor_msgs::CameraInfo roi = Info(640, 480, "plumb_bob", {0, 0, 0, 0, 0});
  roi.roi.width = std::numeric_limits<uint32_t>::max();
  roi.roi.height = 10;
  Camera camera;
  std::string error;
  EXPECT_FALSE(CameraFromCameraInfo(roi, &camera, &error));
  EXPECT_NE(error.find("roi"), std::string::npos) << error;

  // Binning larger than the image leaves no pixel.
  sensor_msgs::CameraInfo binned = Info(640, 480, "plumb_bob", {0, 0, 0, 0, 0});
  binned.binning_x = std::numeric_limits<uint32_t>::max();
  EXPECT_FALSE(CameraFromCameraInfo(binned, &camera, &error));
  EXPECT_NE(error.find("binning"), std::string::npos) << error;
}

TEST(MsgConversion, CompressedImagesDecode) {
  // Smooth, like a camera image (JPEG of noise is far from its input by design).
  cv::Mat colour(48, 64, CV_8UC3);
  for (int y = 0; y < colour.rows; ++y) {
    for (int x = 0; x < colour.cols; ++x)
      colour.at<cv::Vec3b>(y, x) = cv::Vec3b(4 * x, 5 * y, 2 * x + 3 * y);
  }
  const cv::Mat grey(48, 64, CV_8UC1, cv::Scalar(77));
  for (const std::string format : {"png", "jpeg"}) {
    for (const cv::Mat& mat : {colour, grey}) {
      sensor_msgs::CompressedImage compressed;
      std::string error;
      ASSERT_TRUE(EncodeCompressedImage(mat, format, 95, &compressed, &error)) << error;
      EXPECT_NE(compressed.format.find(format), std::string::npos);
      compressed.header.frame_id = "camera_optical";
      compressed.header.stamp = ros::Time(12.5);
      sensor_msgs::Image image;
      ASSERT_TRUE(DecodeCompressedImage(compressed, &image, &error)) << error;
      EXPECT_EQ(image.width, 64u);
      EXPECT_EQ(image.height, 48u);
      EXPECT_EQ(image.encoding, mat.channels() == 1 ? "mono8" : "bgr8");
      EXPECT_EQ(image.header.frame_id, "camera_optical");
      EXPECT_EQ(image.header.stamp, ros::Time(12.5));
      const cv::Mat decoded(image.height, image.width, mat.type(), image.data.data(), image.step);
      // PNG is lossless; JPEG is not, but stays close on average.
      const double mean_error = cv::norm(decoded, mat, cv::NORM_L1) / mat.total() / mat.channels();
      if (format == "png") {
        EXPECT_EQ(mean_error, 0);
      } else {
        EXPECT_LT(mean_error, 3);
      }
    }
  }
}

TEST(MsgConversion, BadCompressedImagesFailClearly) {
  sensor_msgs::CompressedImage compressed;
  sensor_msgs::Image image;
  std::string error;
  EXPECT_FALSE(DecodeCompressedImage(compressed, &image, &error));
  EXPECT_NE(error.find("no data"), std::string::npos) << error;
  compressed.format = "jpeg";
  compressed.data = {0xff, 0xd8, 0xff, 0x00, 0x12, 0x34};  // a JPEG header, then garbage
  EXPECT_FALSE(DecodeCompressedImage(compressed, &image, &error));
  EXPECT_NE(error.find("does not decode"), std::string::npos) << error;
  compressed.format = "16UC1; compressedDepth png";
  EXPECT_FALSE(DecodeCompressedImage(compressed, &image, &error));
  EXPECT_NE(error.find("depth"), std::string::npos) << error;
  compressed.format = "theora";
  EXPECT_FALSE(DecodeCompressedImage(compressed, &image, &error));
  EXPECT_NE(error.find("not JPEG or PNG"), std::string::npos) << error;
  // 16-bit PNG: decodes, but is no camera image the node localises on.
  const cv::Mat deep(8, 8, CV_16UC1, cv::Scalar(1000));
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", deep, png));
  compressed.format = "png";
  compressed.data = png;
  EXPECT_FALSE(DecodeCompressedImage(compressed, &image, &error));
  EXPECT_NE(error.find("8-bit"), std::string::npos) << error;
  EXPECT_FALSE(EncodeCompressedImage(cv::Mat(4, 4, CV_8UC1), "webp", 90, &compressed, &error));
}

TEST(MsgConversion, ResultMessage) {
  LocaliseResult r;
  r.status = LocaliseStatus::kLocalised;
  r.pose.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3));
  r.score = 0.55;
  r.difficulty = Difficulty::kMedium;
  r.k = 10;
  r.k_star = 7;
  r.pairs_matched = 7;
  r.retrieved = {4, 2, 9};
  r.retrieved_similarities = {0.7f, 0.6f, 0.5f};
  r.pose.num_matches = 900;
  r.pose.num_correspondences = 600;
  r.pose.num_inliers = 321;
  r.pose.runner_up_inliers = 12;
  r.pose.confidence = 0.9;
  r.times.features_ms = 11;
  r.times.retrieval_ms = 1;
  r.times.matching_ms = 22;
  r.times.pose_ms = 33;
  std_msgs::Header header;
  header.frame_id = "map";
  header.stamp = ros::Time(12, 5);
  const air_hloc::LocalisationResult msg = ToResultMsg(r, header, 45.5);
  EXPECT_EQ(msg.header.frame_id, "map");
  EXPECT_EQ(msg.header.stamp, ros::Time(12, 5));
  EXPECT_TRUE(msg.success);
  EXPECT_NEAR(msg.pose.pose.position.x, -1, 1e-12);  // camera centre of cam_from_world
  EXPECT_EQ(msg.difficulty, air_hloc::LocalisationResult::DIFFICULTY_MEDIUM);
  EXPECT_EQ(msg.k, 10u);
  EXPECT_EQ(msg.k_star, 7u);
  EXPECT_EQ(msg.retrieved_ids, (std::vector<int32_t>{4, 2, 9}));
  EXPECT_EQ(msg.retrieved_similarities.size(), 3u);
  EXPECT_EQ(msg.matches, 900u);
  EXPECT_EQ(msg.correspondences, 600u);
  EXPECT_EQ(msg.inliers, 321u);
  EXPECT_EQ(msg.runner_up_inliers, 12u);
  EXPECT_DOUBLE_EQ(msg.confidence, 0.9);
  EXPECT_DOUBLE_EQ(msg.t_matching_ms, 22);
  EXPECT_DOUBLE_EQ(msg.delay_ms, 45.5);

  LocaliseResult failed;
  failed.message = "too few PnP inliers (3 of 40)";
  const air_hloc::LocalisationResult none = ToResultMsg(failed, header, 0);
  EXPECT_FALSE(none.success);
  EXPECT_EQ(none.message, failed.message);
  EXPECT_EQ(none.pose.pose.orientation.w, 1);  // a valid quaternion without a pose
  EXPECT_EQ(none.difficulty, air_hloc::LocalisationResult::DIFFICULTY_HARD);
}

}  // namespace
}  // namespace air_hloc
