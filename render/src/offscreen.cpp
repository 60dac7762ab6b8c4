// OSMesa context + vtkGenericOpenGLRenderWindow (see offscreen.hpp and docs/rendering.md).
#include "rubble/render/offscreen.hpp"

#include <GL/osmesa.h>
#include <dlfcn.h>
#include <link.h>
#include <vtkCallbackCommand.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>
#include <vtkPNGWriter.h>
#include <vtkSmartPointer.h>
#include <vtkUnsignedCharArray.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

namespace rubble::render {

namespace {

// The OSMesa default framebuffer only has to exist so that the context can be made current:
// VTK renders offscreen into its own framebuffer objects of the window's size.
constexpr int kOsMesaBufferSize = 16;

std::string LibraryOf(const void* address) {
  Dl_info info{};
  if (address == nullptr || dladdr(address, &info) == 0 || info.dli_fname == nullptr) return "";
  return info.dli_fname;
}

}  // namespace

void OffscreenContext::CheckLinkSetup() {
  const void* gl_clear = dlsym(RTLD_DEFAULT, "glClear");
  const std::string gl_lib = LibraryOf(gl_clear);
  if (gl_lib.find("OSMesa") == std::string::npos) {
    throw std::runtime_error(
        "renderer: OpenGL calls bind to '" + (gl_lib.empty() ? "nothing" : gl_lib) +
        "' instead of libOSMesa; link the executable with rubble_link_render() (OSMesa first)");
  }
  // The symbol must come from the main program (the shim's object code, exported), not from
  // libGLX, whichever object this renderer is in (the executable or librubble_render.so):
  // the link maps of the object defining it and of the main program (dlopen(nullptr)).
  const void* shim = dlsym(RTLD_DEFAULT, "glXGetProcAddressARB");
  Dl_info shim_info{};
  link_map* shim_map = nullptr;
  link_map* main_map = nullptr;
  void* main_program = dlopen(nullptr, RTLD_LAZY);
  const bool shim_ok =
      shim != nullptr && main_program != nullptr &&
      dladdr1(shim, &shim_info, reinterpret_cast<void**>(&shim_map), RTLD_DL_LINKMAP) != 0 &&
      dlinfo(main_program, RTLD_DI_LINKMAP, &main_map) == 0 && shim_map != nullptr &&
      shim_map == main_map;
  if (main_program != nullptr) dlclose(main_program);
  if (!shim_ok) {
    throw std::runtime_error(
        "renderer: the GLX shim (glXGetProcAddressARB) is not exported by the executable; link it "
        "with rubble_link_render()");
  }
}

struct OffscreenContext::Impl {
  OSMesaContext context = nullptr;
  std::vector<unsigned char> buffer =
      std::vector<unsigned char>(4 * kOsMesaBufferSize * kOsMesaBufferSize);
  vtkSmartPointer<vtkGenericOpenGLRenderWindow> window;
  vtkNew<vtkCallbackCommand> make_current, is_current, supports_gl, is_direct;
  vtkNew<vtkUnsignedCharArray> pixels;
  int width = 0, height = 0;

  bool MakeCurrent() {
    return OSMesaMakeCurrent(context, buffer.data(), GL_UNSIGNED_BYTE, kOsMesaBufferSize,
                             kOsMesaBufferSize) == GL_TRUE;
  }

  static void OnMakeCurrent(vtkObject*, unsigned long, void* client, void*) {
    static_cast<Impl*>(client)->MakeCurrent();
  }
  static void OnIsCurrent(vtkObject*, unsigned long, void* client, void* call) {
    *static_cast<bool*>(call) = OSMesaGetCurrentContext() == static_cast<Impl*>(client)->context;
  }
  static void OnTrue(vtkObject*, unsigned long, void*, void* call) { *static_cast<int*>(call) = 1; }
};

OffscreenContext::OffscreenContext(int width, int height) : impl_(std::make_unique<Impl>()) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384) {
    throw std::runtime_error("renderer: image size " + std::to_string(width) + "x" +
                             std::to_string(height) + " out of range 1..16384");
  }
  CheckLinkSetup();
  const int attributes[] = {OSMESA_FORMAT,
                            OSMESA_RGBA,
                            OSMESA_DEPTH_BITS,
                            24,
                            OSMESA_STENCIL_BITS,
                            8,
                            OSMESA_ACCUM_BITS,
                            0,
                            OSMESA_PROFILE,
                            OSMESA_CORE_PROFILE,
                            OSMESA_CONTEXT_MAJOR_VERSION,
                            3,
                            OSMESA_CONTEXT_MINOR_VERSION,
                            2,
                            0};
  impl_->context = OSMesaCreateContextAttribs(attributes, nullptr);
  if (impl_->context == nullptr) {
    throw std::runtime_error("renderer: OSMesaCreateContextAttribs failed (OpenGL 3.2 core)");
  }
  if (!impl_->MakeCurrent()) {
    OSMesaDestroyContext(impl_->context);
    throw std::runtime_error("renderer: OSMesaMakeCurrent failed");
  }
  auto& w = impl_->window;
  w = vtkSmartPointer<vtkGenericOpenGLRenderWindow>::New();
  impl_->make_current->SetClientData(impl_.get());
  impl_->make_current->SetCallback(&Impl::OnMakeCurrent);
  impl_->is_current->SetClientData(impl_.get());
  impl_->is_current->SetCallback(&Impl::OnIsCurrent);
  impl_->supports_gl->SetCallback(&Impl::OnTrue);
  impl_->is_direct->SetCallback(&Impl::OnTrue);
  w->AddObserver(vtkCommand::WindowMakeCurrentEvent, impl_->make_current);
  w->AddObserver(vtkCommand::WindowIsCurrentEvent, impl_->is_current);
  w->AddObserver(vtkCommand::WindowSupportsOpenGLEvent, impl_->supports_gl);
  w->AddObserver(vtkCommand::WindowIsDirectEvent, impl_->is_direct);
  w->SetOffScreenRendering(1);
  w->SetMultiSamples(0);  // MSAA breaks depth peeling; renderers use FXAA instead
  w->SetReadyForRendering(true);
  w->SetMapped(1);
  w->SetIsCurrent(true);
  Resize(width, height);
}

OffscreenContext::~OffscreenContext() {
  if (impl_->window) {
    impl_->MakeCurrent();
    impl_->window->Finalize();
    impl_->window->RemoveAllObservers();
    impl_->window = nullptr;
  }
  if (OSMesaGetCurrentContext() == impl_->context) OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
  OSMesaDestroyContext(impl_->context);
}

vtkGenericOpenGLRenderWindow* OffscreenContext::Window() const { return impl_->window; }

void OffscreenContext::Resize(int width, int height) {
  impl_->width = width;
  impl_->height = height;
  impl_->window->SetSize(width, height);
}

int OffscreenContext::Width() const { return impl_->width; }
int OffscreenContext::Height() const { return impl_->height; }

void OffscreenContext::RenderTo(Image& image) {
  impl_->MakeCurrent();
  impl_->window->Render();
  ReadPixels(image);
}

void OffscreenContext::ReadPixels(Image& image) {
  const int w = impl_->width, h = impl_->height;
  impl_->MakeCurrent();
  if (impl_->window->GetPixelData(0, 0, w - 1, h - 1, /*front=*/0, impl_->pixels, 0) != 1) {
    throw std::runtime_error("renderer: reading the pixels back failed");
  }
  image.width = w;
  image.height = h;
  image.rgb.resize(static_cast<std::size_t>(w) * h * 3);
  const unsigned char* src = impl_->pixels->GetPointer(0);
  const std::size_t row = static_cast<std::size_t>(w) * 3;
  for (int y = 0; y < h; ++y) {  // OpenGL rows are bottom-up
    std::memcpy(image.rgb.data() + row * y, src + row * (h - 1 - y), row);
  }
}

void WritePng(const Image& image, const std::string& path, int compression) {
  if (image.width < 1 || image.height < 1 ||
      image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3) {
    throw std::runtime_error("WritePng: empty or inconsistent image for " + path);
  }
  vtkNew<vtkImageData> data;
  data->SetDimensions(image.width, image.height, 1);
  data->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* dst = static_cast<unsigned char*>(data->GetScalarPointer());
  const std::size_t row = static_cast<std::size_t>(image.width) * 3;
  for (int y = 0; y < image.height; ++y) {  // vtkImageData rows are bottom-up
    std::memcpy(dst + row * (image.height - 1 - y), image.rgb.data() + row * y, row);
  }
  // Check writability first: VTK reports I/O errors through its multi-line output window.
  if (std::FILE* probe = std::fopen(path.c_str(), "wb")) {
    std::fclose(probe);
  } else {
    throw std::runtime_error("cannot write PNG " + path + ": " + std::strerror(errno));
  }
  vtkNew<vtkPNGWriter> writer;
  writer->SetCompressionLevel(compression);
  writer->SetFileName(path.c_str());
  writer->SetInputData(data);
  writer->Write();
  if (writer->GetErrorCode() != 0) {
    throw std::runtime_error("cannot write PNG " + path);
  }
}

Image ReadPng(const std::string& path) {
  vtkNew<vtkPNGReader> reader;
  if (reader->CanReadFile(path.c_str()) == 0) throw std::runtime_error("cannot read PNG " + path);
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* data = reader->GetOutput();
  int dims[3];
  data->GetDimensions(dims);
  const int comps = data->GetNumberOfScalarComponents();
  if (reader->GetErrorCode() != 0 || dims[0] < 1 || dims[1] < 1 ||
      data->GetScalarType() != VTK_UNSIGNED_CHAR || comps < 1 || comps > 4) {
    throw std::runtime_error("cannot read PNG " + path + " (8-bit grey, RGB or RGBA expected)");
  }
  Image image;
  image.width = dims[0];
  image.height = dims[1];
  image.rgb.resize(static_cast<std::size_t>(dims[0]) * dims[1] * 3);
  const auto* src = static_cast<const unsigned char*>(data->GetScalarPointer());
  for (int y = 0; y < dims[1]; ++y) {
    const unsigned char* row = src + static_cast<std::size_t>(dims[1] - 1 - y) * dims[0] * comps;
    for (int x = 0; x < dims[0]; ++x) {
      unsigned char* dst = image.rgb.data() + (static_cast<std::size_t>(y) * dims[0] + x) * 3;
      for (int c = 0; c < 3; ++c) dst[c] = row[x * comps + (comps >= 3 ? c : 0)];
    }
  }
  return image;
}

}  // namespace rubble::render
