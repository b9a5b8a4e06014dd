# osteon_embree_device: the Embree device and scene handles with the error handling that every
# Embree user of osteon (metrics' SurfaceIndex, sim's RayCaster, report's MeshRenderer) needs.
# Only those modules' src/ files include it: Embree stays out of every other public header.
osteon_add_library(embree_device
  SOURCES
    src/device.cpp
  PUBLIC_DEPS osteon::core embree)
