// osteon::embree_device: an Embree device and a scene that release themselves, and turn
// Embree's asynchronous error callback into a DependencyError thrown from a safe place.
//
// Embree reports errors through a callback that may run on any thread (even inside
// rtcIntersect1), so the device keeps the first message and throw_if_failed() rethrows it
// after each step. Default device configuration on purpose: Embree's "threads=N" option would
// install a process-wide tbb::global_control and throttle every other TBB loop of the program.
#pragma once

#include <memory>
#include <string>

// Embree 3's own handle typedefs (rtcore_device.h, rtcore_geometry.h; Debian builds Embree
// without an API namespace), repeated so that this header does not pull in <embree3/rtcore.h>:
// public headers stay free of heavy includes (tests/header_hygiene.cmake).
typedef struct RTCDeviceTy* RTCDevice;
typedef struct RTCSceneTy* RTCScene;

namespace osteon::embree_device {

class Device {
 public:
  /// `owner` starts every error message, e.g. "metrics::SurfaceIndex". Throws
  /// DependencyError when Embree cannot create a device (e.g. an unsupported CPU).
  explicit Device(std::string owner);
  ~Device();
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  RTCDevice get() const { return device_; }
  /// Throws DependencyError "<owner>: Embree failed while <step>: <message>" when Embree has
  /// reported an error since the device was created.
  void throw_if_failed(const char* step) const;

 private:
  struct ErrorSink;
  static void on_error(void* sink, int code, const char* message);
  std::string owner_;
  std::unique_ptr<ErrorSink> errors_;  // stable address: Embree keeps a pointer to it
  RTCDevice device_ = nullptr;
};

/// A scene of `device`. Declare it after its device: the scene must be released first.
class Scene {
 public:
  /// Throws DependencyError when Embree cannot create the scene.
  explicit Scene(const Device& device);
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  RTCScene get() const { return scene_; }

 private:
  RTCScene scene_ = nullptr;
};

}  // namespace osteon::embree_device
