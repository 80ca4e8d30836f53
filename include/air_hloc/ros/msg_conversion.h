// Conversions between the core's types and ROS messages. No node state here, so that the
// conventions (REP-103 covariance order, a_from_b poses) are unit-tested in one place.
#pragma once

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/PoseWithCovariance.h>
#include <geometry_msgs/Transform.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>

#include <boost/array.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "air_hloc/LocalisationResult.h"
#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/localiser.h"

namespace air_hloc {

using RosCovariance = boost::array<double, 36>;

// A Pose message holds frame b's pose in frame a, i.e. the transform a_from_b.
geometry_msgs::Pose ToPoseMsg(const Rigid3d& a_from_b);
Rigid3d FromPoseMsg(const geometry_msgs::Pose& pose);
geometry_msgs::Transform ToTransformMsg(const Rigid3d& a_from_b);
Rigid3d FromTransformMsg(const geometry_msgs::Transform& transform);

// The core's covariance is ordered [rotation (3), camera centre (3)] (see pose/refine.h);
// ROS (REP-103, PoseWithCovariance) wants [x, y, z, rot_x, rot_y, rot_z], row-major, with
// rotations about the fixed (world) axes, as the core's are. So only the blocks swap.
RosCovariance CovarianceToRos(const Matrix6d& core_covariance);
Matrix6d CovarianceFromRos(const RosCovariance& ros_covariance);

// A pose with its covariance (core convention) for the wire: an unusable covariance (zero,
// not positive definite, not finite) goes out as UnknownCovariance(), never as zeros.
geometry_msgs::PoseWithCovariance ToPoseWithCovariance(const Rigid3d& a_from_b,
                                                       const Matrix6d& covariance);
// map_from_camera with its covariance, from a successful result.
geometry_msgs::PoseWithCovariance ToPoseWithCovariance(const LocaliseResult& result);

// Largest image width or height the node takes (camera_info and images): no camera a robot
// carries comes near it, and it keeps every size product well inside 64 bits and cv::Mat's
// int dimensions.
constexpr int kMaxImageSide = 1 << 15;

// sensor_msgs/CameraInfo -> Camera. K (not P) gives the intrinsics, since the node is fed
// the unrectified image; binning and ROI are applied. Distortion: none or all-zero ->
// PINHOLE; plumb_bob or rational_polynomial with only k1, k2, p1, p2 -> OPENCV, with k3
// or k4-k6 -> FULL_OPENCV; equidistant -> OPENCV_FISHEYE. Another model with non-zero D,
// or non-zero coefficients beyond the model's (thin prism, tilt), fails with a message
// naming them: feed image_rect then.
bool CameraFromCameraInfo(const sensor_msgs::CameraInfo& info, Camera* camera, std::string* error);
// The inverse, for the bag tool and tests (plumb_bob with 5 coefficients where the model
// allows, else rational_polynomial or equidistant; P = [K | 0]).
sensor_msgs::CameraInfo CameraInfoFromCamera(const Camera& camera);

// Encodings the node can localise on: 8-bit mono, colour and Bayer. False with a message
// naming the encoding otherwise (32FC1 depth, 16UC1, ...).
bool CheckImageEncoding(const std::string& encoding, std::string* error);
// Checks the encoding, the size (at most kMaxImageSide a side, equal to the camera's), the
// step (at least width * channels) and the data (at least step * height bytes; all in 64
// bits), then converts to
// an 8-bit cv::Mat (mono8 stays mono8, the rest becomes bgr8). Never throws.
bool ImageToMat(const sensor_msgs::Image& image, const Camera& camera, cv::Mat* mat,
                std::string* error);
// A bgr8 or mono8 message from an 8-bit cv::Mat (1 or 3 channels).
sensor_msgs::Image MatToImage(const cv::Mat& mat, const std::string& frame_id);

// sensor_msgs/CompressedImage (JPEG or PNG, as compressed_image_transport writes it) ->
// a mono8 or bgr8 Image with the same header, decoded with cv::imdecode. False with a
// message for another format (compressedDepth, theora, ...), data that does not decode, or
// a 16-bit image. Never throws.
bool DecodeCompressedImage(const sensor_msgs::CompressedImage& compressed,
                           sensor_msgs::Image* image, std::string* error);
// The inverse for the bag tool and tests: an 8-bit 1- or 3-channel cv::Mat as "jpeg"
// (quality 0..100) or "png", with compressed_image_transport's format string.
bool EncodeCompressedImage(const cv::Mat& mat, const std::string& format, int jpeg_quality,
                           sensor_msgs::CompressedImage* compressed, std::string* error);

// LocaliseResult -> air_hloc/LocalisationResult. The header is the caller's (image stamp,
// map frame); delay_ms is the image stamp to publication time.
air_hloc::LocalisationResult ToResultMsg(const LocaliseResult& result,
                                         const std_msgs::Header& header, double delay_ms);

}  // namespace air_hloc
