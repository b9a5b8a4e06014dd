#include "osteon/embree_device/device.h"

#include <embree3/rtcore.h>

#include <mutex>

#include "osteon/core/error.h"

namespace osteon::embree_device {
namespace {

const char* error_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "no error";
    case RTC_ERROR_UNKNOWN: return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "unrecognised error code";
}

}  // namespace

struct Device::ErrorSink {
  std::mutex mutex;
  std::string first_message;
};

// Embree's RTCErrorFunction takes an RTCError; the header declares int so it need not include
// Embree; a thin adapter below passes one to the other.
void Device::on_error(void* user, int code, const char* message) {
  auto* sink = static_cast<ErrorSink*>(user);
  std::lock_guard<std::mutex> lock(sink->mutex);
  if (sink->first_message.empty()) {
    sink->first_message = std::string(error_name(static_cast<RTCError>(code))) + (message ? std::string(": ") + message : std::string());
  }
}

Device::Device(std::string owner) : owner_(std::move(owner)), errors_(std::make_unique<ErrorSink>()) {
  device_ = rtcNewDevice(nullptr);
  if (!device_) {
    throw DependencyError(owner_ + ": cannot create an Embree device: " + error_name(rtcGetDeviceError(nullptr)));
  }
  rtcSetDeviceErrorFunction(
      device_, [](void* user, RTCError code, const char* message) { on_error(user, static_cast<int>(code), message); },
      errors_.get());
}

Device::~Device() {
  if (device_) rtcReleaseDevice(device_);
}

void Device::throw_if_failed(const char* step) const {
  const RTCError code = rtcGetDeviceError(device_);
  std::string message;
  {
    std::lock_guard<std::mutex> lock(errors_->mutex);
    message = errors_->first_message;
  }
  if (code != RTC_ERROR_NONE || !message.empty()) {
    if (message.empty()) message = error_name(code);
    throw DependencyError(owner_ + ": Embree failed while " + step + ": " + message);
  }
}

Scene::Scene(const Device& device) {
  scene_ = rtcNewScene(device.get());
  device.throw_if_failed("creating the scene");
}

Scene::~Scene() {
  if (scene_) rtcReleaseScene(scene_);
}

}  // namespace osteon::embree_device
