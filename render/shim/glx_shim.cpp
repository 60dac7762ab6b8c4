// GLX shim for headless VTK on Debian's X-only VTK build (docs/rendering.md).
//
// Debian's GLEW resolves every OpenGL entry point through glXGetProcAddressARB and refuses to
// initialise without a GLX display. These four C functions, compiled into the executable and
// exported from it (-Wl,--export-dynamic-symbol), take precedence over libGLX's and route the
// look-ups to OSMesa. rubble_link_render() links this file and exports the symbols.
#include <GL/osmesa.h>

#include <cstring>

namespace {

using GlProc = void (*)();

// GLEW asks for glXGetCurrentDisplay and fails when it returns null; any non-null pointer will
// do because nothing dereferences it.
void* DummyCurrentDisplay() {
  static int dummy_display = 0;
  return &dummy_display;
}

}  // namespace

extern "C" {

__attribute__((visibility("default"), used)) GlProc glXGetProcAddressARB(
    const unsigned char* name) {
  if (name == nullptr) return nullptr;
  const char* n = reinterpret_cast<const char*>(name);
  if (std::strcmp(n, "glXGetCurrentDisplay") == 0) {
    return reinterpret_cast<GlProc>(&DummyCurrentDisplay);
  }
  return reinterpret_cast<GlProc>(OSMesaGetProcAddress(n));
}

__attribute__((visibility("default"), used)) GlProc glXGetProcAddress(const unsigned char* name) {
  return glXGetProcAddressARB(name);
}

__attribute__((visibility("default"), used)) int glXQueryVersion(void* /*display*/, int* major,
                                                                 int* minor) {
  if (major != nullptr) *major = 1;
  if (minor != nullptr) *minor = 4;
  return 1;
}

__attribute__((visibility("default"), used)) const char* glXGetClientString(void* /*display*/,
                                                                            int /*name*/) {
  return "";
}

}  // extern "C"
