// Shared by the recon stages' option checks: one wording for "Options::name must be range, got value".
#pragma once

#include <cstdio>
#include <string>

#include "osteon/core/error.h"

namespace osteon::recon::detail {

/// `value` as the messages print it (%.6g).
inline std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

/// Throws InvalidInput("<options>::<name> must be <range>, got <value>") unless `ok`.
inline void require_option(bool ok, const char* options, const char* name, const char* range, double value) {
  if (!ok) throw InvalidInput(std::string(options) + "::" + name + " must be " + range + ", got " + number(value));
}

}  // namespace osteon::recon::detail
