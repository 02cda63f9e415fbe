// STUB, NOT ROS 2: see tests/deploy/ros2_stub/README.md.
#pragma once
#include <memory>

namespace geometry_msgs::msg
{
struct Vector3
{
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
};

struct Twist
{
  using SharedPtr = std::shared_ptr<Twist>;
  Vector3 linear;
  Vector3 angular;
};
}  // namespace geometry_msgs::msg
