// STUB, NOT ROS 2: see tests/deploy/ros2_stub/README.md. Only what docs/deploy.md's sketch uses.
#pragma once
#include <cstdio>
#include <functional>
#include <memory>
#include <string>

namespace rclcpp
{
struct Logger
{
};

template <class Msg>
class Publisher
{
public:
  using SharedPtr = std::shared_ptr<Publisher>;
  void publish(const Msg & msg) { last = msg; }
  Msg last;
};

template <class Msg>
class Subscription
{
public:
  using SharedPtr = std::shared_ptr<Subscription>;
  std::function<void(typename Msg::SharedPtr)> callback;
};

class Node
{
public:
  explicit Node(const std::string & name) : name_(name) {}
  virtual ~Node() = default;

  template <class Msg>
  typename Publisher<Msg>::SharedPtr create_publisher(const std::string &, int)
  {
    return std::make_shared<Publisher<Msg>>();
  }

  template <class Msg, class Callback>
  typename Subscription<Msg>::SharedPtr create_subscription(
    const std::string &, int, Callback && callback)
  {
    auto s = std::make_shared<Subscription<Msg>>();
    s->callback = std::forward<Callback>(callback);
    return s;
  }

  Logger get_logger() const { return Logger{}; }

private:
  std::string name_;
};

inline void init(int, char **) {}
inline void spin(const std::shared_ptr<Node> &) {}
inline void shutdown() {}
}  // namespace rclcpp

#define RCLCPP_INFO(logger, ...) \
  ((void)(logger), std::printf(__VA_ARGS__), std::printf("\n"))
#define RCLCPP_ERROR(logger, ...) \
  ((void)(logger), std::fprintf(stderr, __VA_ARGS__), std::fprintf(stderr, "\n"))
