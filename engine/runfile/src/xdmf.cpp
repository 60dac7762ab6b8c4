// The XDMF sidecar (xdmf.hpp; docs/hdf5-schema.md, "The XDMF sidecar and ParaView").
#include "xdmf.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "rubble/engine/scene.hpp"  // InputError

#ifndef RUBBLE_VERSION
#define RUBBLE_VERSION "unknown"
#endif

namespace rubble::runfile {
namespace {

std::string XmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

std::string XdmfFrameName(std::int64_t k) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%06lld", static_cast<long long>(k));
  return name;
}

std::string XdmfPathFor(const std::string& path) {
  std::filesystem::path p(path);
  p.replace_extension(".xmf");
  if (p.string() == path) return path + ".xmf";
  return p.string();
}

void XdmfSidecar::Lock(const std::string& xmf_path, const std::string& h5_path) {
  path_ = xmf_path;
  fd_ = ::open(xmf_path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  created_ = fd_ >= 0;
  if (fd_ < 0 && errno == EEXIST) fd_ = ::open(xmf_path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd_ < 0) {
    throw InputError(h5_path + ": cannot create run file: " + std::strerror(errno) +
                     " (its XDMF sidecar " + xmf_path + ")");
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    Release();
    throw InputError(err == EWOULDBLOCK ? h5_path + ": another rubble run is writing it (" +
                                              xmf_path + " is locked)"
                                        : xmf_path + ": cannot lock: " + std::strerror(err));
  }
}

void XdmfSidecar::Release() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void XdmfSidecar::RemoveIfCreated() {
  Release();
  if (created_) ::unlink(path_.c_str());
}

void XdmfSidecar::Open(const std::string& h5_path, const RunStatic& run) {
  h5_ = XmlEscape(std::filesystem::path(h5_path).filename().string());
  n_ = run.NumNodes();
  e_ = run.NumElements();
  has_frame_ = run.has_frame;
  has_plasticity_ = run.has_plasticity;
  if (::ftruncate(fd_, 0) != 0) {
    throw WriteError(path_ + ": cannot write XDMF sidecar: " + std::strerror(errno));
  }
  const std::string header =
      "<?xml version=\"1.0\" ?>\n"
      "<!-- rubble run: " +
      h5_ +
      " (written by rubble " RUBBLE_VERSION
      "; see docs/hdf5-schema.md) -->\n"
      "<Xdmf Version=\"3.0\">\n"
      "  <Domain>\n"
      "    <Grid Name=\"rubble\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  end_ = 0;
  WriteAtEnd(header, /*advance=*/true);
  WriteAtEnd(Footer(), /*advance=*/false);
}

void XdmfSidecar::AddFrame(std::int64_t k, double time) {
  grid_.clear();
  AppendGrid(k, time, grid_);
  const std::size_t grid_size = grid_.size();
  grid_ += Footer();
  Pwrite(grid_);
  end_ += static_cast<off_t>(grid_size);
}

void XdmfSidecar::WriteAtEnd(const std::string& text, bool advance) {
  Pwrite(text);
  if (advance) end_ += static_cast<off_t>(text.size());
}

void XdmfSidecar::Pwrite(const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t w =
        ::pwrite(fd_, text.data() + done, text.size() - done, end_ + static_cast<off_t>(done));
    if (w < 0) {
      if (errno == EINTR) continue;
      throw WriteError(path_ + ": cannot write XDMF sidecar: " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(w);
  }
}

void XdmfSidecar::Item(std::string& out, const std::string& dims, const char* number_type,
                       int precision, const std::string& dataset) const {
  out += "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + number_type + "\" Precision=\"" +
         std::to_string(precision) + "\" Format=\"HDF\">" + h5_ + ":" + dataset + "</DataItem>";
}

void XdmfSidecar::Frame(std::string& out, const std::string& group, const std::string& dims,
                        const char* number_type, int precision, const char* name) const {
  Item(out, dims, number_type, precision, group + "/" + name);
}

void XdmfSidecar::AppendGrid(std::int64_t k, double time, std::string& out) const {
  const std::string name = XdmfFrameName(k), group = std::string(kXdmfGroup) + "/" + name;
  char time_text[40];
  std::snprintf(time_text, sizeof time_text, "%.17g", time);
  const std::string n = std::to_string(n_), e = std::to_string(e_);
  out += "      <Grid Name=\"" + name + "\" GridType=\"Uniform\">\n";
  out += "        <Time Value=\"" + std::string(time_text) + "\"/>\n";
  out += "        <Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"" +
         e + "\">";
  Item(out, e + " 2", "Int", 4, "/elements/connectivity");
  out += "</Topology>\n";
  out += "        <Geometry GeometryType=\"XYZ\">";
  Frame(out, group, n + " 3", "Float", 8, "position");
  out += "</Geometry>\n";
  auto attribute = [&](const char* attr, const char* type, const char* center) {
    out += "        <Attribute Name=\"" + std::string(attr) + "\" AttributeType=\"" + type +
           "\" Center=\"" + center + "\">";
  };
  // An attribute over this frame's view of a series, or over a static dataset.
  auto frame_attribute = [&](const char* attr, const char* type, const char* center,
                             const std::string& dims, const char* number_type, int precision) {
    attribute(attr, type, center);
    Frame(out, group, dims, number_type, precision, attr);
    out += "</Attribute>\n";
  };
  auto static_attribute = [&](const char* attr, const char* center, const std::string& dims,
                              const char* number_type, int precision, const std::string& dataset) {
    attribute(attr, "Scalar", center);
    Item(out, dims, number_type, precision, dataset);
    out += "</Attribute>\n";
  };
  frame_attribute("velocity", "Vector", "Node", n + " 3", "Float", 8);
  frame_attribute("angular_velocity", "Vector", "Node", n + " 3", "Float", 8);
  static_attribute("radius", "Node", n, "Float", 8, "/nodes/radius");
  static_attribute("mass", "Node", n, "Float", 8, "/nodes/mass");
  static_attribute("support", "Node", n, "Char", 1, "/nodes/support");
  if (e_ > 0) {
    frame_attribute("intact", "Scalar", "Cell", e, "UChar", 1);
    if (has_plasticity_) {
      for (const ElementSeriesField& f : kElementSeriesFields) {
        frame_attribute(f.name, "Scalar", "Cell", e, "Float", 8);
      }
    }
  }
  if (has_frame_) {
    static_attribute("member_kind", "Cell", e, "Char", 1, "/elements/member_kind");
    static_attribute("storey", "Cell", e, "Int", 4, "/elements/storey");
  }
  out += "      </Grid>\n";
}

}  // namespace rubble::runfile
