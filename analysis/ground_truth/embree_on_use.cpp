// Embree loaded on first use. Only the ground truth (rtao.cpp) traces rays, but every tessera process
// used to map libembree3 at start-up and relocate it: about 4 ms of a `tessera recost` that takes
// tens (docs/fidelity.md, "Fast recost speed"). The executables therefore do not link it; these
// definitions of the Embree functions rtao.cpp calls (same names and signatures as rtcore.h declares)
// load the library with dlopen the first time one is called and forward to its own.
#include <dlfcn.h>
#include <embree3/rtcore.h>

#include <mutex>
#include <string>

#include "sim/common.h"

#ifndef TESSERA_EMBREE_LIBRARY
#define TESSERA_EMBREE_LIBRARY "libembree3.so.3"
#endif

namespace {

void* embree_symbol(const char* name) {
  static void* lib = [] {
    void* h = dlopen(TESSERA_EMBREE_LIBRARY, RTLD_NOW | RTLD_LOCAL);
    if (!h) throw tessera::InternalError(std::string("cannot load Embree (") + TESSERA_EMBREE_LIBRARY + "): " + dlerror());
    return h;
  }();
  void* f = dlsym(lib, name);
  if (!f) throw tessera::InternalError(std::string("Embree has no ") + name);
  return f;
}

// The library's own function of the same name, looked up once.
#define TESSERA_EMBREE_FORWARD(ret, name, params, args)                                  \
  extern "C" ret name params {                                                           \
    static const auto f = reinterpret_cast<decltype(&::name)>(embree_symbol(#name));     \
    return f args;                                                                       \
  }

}  // namespace

TESSERA_EMBREE_FORWARD(RTCDevice, rtcNewDevice, (const char* config), (config))
TESSERA_EMBREE_FORWARD(void, rtcReleaseDevice, (RTCDevice device), (device))
TESSERA_EMBREE_FORWARD(ssize_t, rtcGetDeviceProperty, (RTCDevice device, enum RTCDeviceProperty prop), (device, prop))
TESSERA_EMBREE_FORWARD(enum RTCError, rtcGetDeviceError, (RTCDevice device), (device))
TESSERA_EMBREE_FORWARD(void, rtcSetDeviceErrorFunction, (RTCDevice device, RTCErrorFunction error, void* userPtr),
                       (device, error, userPtr))
TESSERA_EMBREE_FORWARD(RTCScene, rtcNewScene, (RTCDevice device), (device))
TESSERA_EMBREE_FORWARD(void, rtcReleaseScene, (RTCScene scene), (scene))
TESSERA_EMBREE_FORWARD(void, rtcSetSceneBuildQuality, (RTCScene scene, enum RTCBuildQuality quality), (scene, quality))
TESSERA_EMBREE_FORWARD(void, rtcCommitScene, (RTCScene scene), (scene))
TESSERA_EMBREE_FORWARD(unsigned int, rtcAttachGeometry, (RTCScene scene, RTCGeometry geometry), (scene, geometry))
TESSERA_EMBREE_FORWARD(RTCGeometry, rtcGetGeometry, (RTCScene scene, unsigned int geomID), (scene, geomID))
TESSERA_EMBREE_FORWARD(RTCGeometry, rtcNewGeometry, (RTCDevice device, enum RTCGeometryType type), (device, type))
TESSERA_EMBREE_FORWARD(void, rtcReleaseGeometry, (RTCGeometry geometry), (geometry))
TESSERA_EMBREE_FORWARD(void, rtcCommitGeometry, (RTCGeometry geometry), (geometry))
TESSERA_EMBREE_FORWARD(void*, rtcSetNewGeometryBuffer,
                       (RTCGeometry geometry, enum RTCBufferType type, unsigned int slot, enum RTCFormat format,
                        size_t byteStride, size_t itemCount),
                       (geometry, type, slot, format, byteStride, itemCount))
TESSERA_EMBREE_FORWARD(void*, rtcGetGeometryBufferData, (RTCGeometry geometry, enum RTCBufferType type, unsigned int slot),
                       (geometry, type, slot))
TESSERA_EMBREE_FORWARD(void, rtcSetGeometryUserData, (RTCGeometry geometry, void* ptr), (geometry, ptr))
TESSERA_EMBREE_FORWARD(void, rtcSetGeometryIntersectFilterFunction, (RTCGeometry geometry, RTCFilterFunctionN filter),
                       (geometry, filter))
TESSERA_EMBREE_FORWARD(void, rtcSetGeometryOccludedFilterFunction, (RTCGeometry geometry, RTCFilterFunctionN filter),
                       (geometry, filter))
TESSERA_EMBREE_FORWARD(void, rtcIntersect1, (RTCScene scene, struct RTCIntersectContext* context, struct RTCRayHit* rayhit),
                       (scene, context, rayhit))
TESSERA_EMBREE_FORWARD(void, rtcOccluded1, (RTCScene scene, struct RTCIntersectContext* context, struct RTCRay* ray),
                       (scene, context, ray))
TESSERA_EMBREE_FORWARD(void, rtcOccluded4,
                       (const int* valid, RTCScene scene, struct RTCIntersectContext* context, struct RTCRay4* ray),
                       (valid, scene, context, ray))
TESSERA_EMBREE_FORWARD(void, rtcOccluded8,
                       (const int* valid, RTCScene scene, struct RTCIntersectContext* context, struct RTCRay8* ray),
                       (valid, scene, context, ray))
TESSERA_EMBREE_FORWARD(void, rtcOccluded16,
                       (const int* valid, RTCScene scene, struct RTCIntersectContext* context, struct RTCRay16* ray),
                       (valid, scene, context, ray))
