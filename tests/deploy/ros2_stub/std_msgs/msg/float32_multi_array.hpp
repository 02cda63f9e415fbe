// STUB, NOT ROS 2: see tests/deploy/ros2_stub/README.md.
#pragma once
#include <memory>
#include <vector>

namespace std_msgs::msg
{
struct Float32MultiArray
{
  using SharedPtr = std::shared_ptr<Float32MultiArray>;
  std::vector<float> data;
};
}  // namespace std_msgs::msg
