// Basic numeric types used across rubble.
#pragma once

#include <limits>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace rubble {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;  // unit quaternion: body frame -> world frame

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace rubble
