// The one place that creates an OpenGL context without any display: an OSMesa (llvmpipe)
// context driving a vtkGenericOpenGLRenderWindow that renders into its own framebuffer objects.
// Collapse frames (collapse_renderer.hpp) and analysis plots (plot.hpp) both render through it.
//
// Requirements on the executable (rubble_link_render() in render/CMakeLists.txt): the GLX shim
// symbols exported from it and libOSMesa first in its link line. The constructor checks both and
// throws std::runtime_error with a clear message otherwise. One context per thread at a time.
#pragma once

#include <memory>

#include "rubble/render/image.hpp"

class vtkGenericOpenGLRenderWindow;

namespace rubble::render {

class OffscreenContext {
 public:
  // Creates the OSMesa context (OpenGL core profile) and a render window of width x height
  // pixels. Throws std::runtime_error when OSMesa or the link set-up is not usable.
  OffscreenContext(int width, int height);
  ~OffscreenContext();
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;

  // Add renderers to this window; do not create interactors (they open X).
  vtkGenericOpenGLRenderWindow* Window() const;
  void Resize(int width, int height);
  int Width() const;
  int Height() const;

  // Renders every renderer of the window and reads the pixels back into `image` (reusing its
  // buffer; top row first).
  void RenderTo(Image& image);
  // Reads the current frame without rendering again.
  void ReadPixels(Image& image);

  // Throws std::runtime_error unless gl* entry points resolve to libOSMesa and the GLX shim is
  // exported by the executable. Called by the constructor; cheap.
  static void CheckLinkSetup();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rubble::render
