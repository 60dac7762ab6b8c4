// MovieWriter: raw RGB frames piped into the ffmpeg CLI (popen).
#include "rubble/render/movie.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <csignal>
#include <cstring>
#include <stdexcept>

namespace rubble::render {

namespace {

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

MovieFormat MovieWriter::FormatFor(const std::string& path) {
  const std::string p = Lower(path);
  auto ends = [&](const char* ext) {
    const std::size_t n = std::strlen(ext);
    return p.size() > n && p.compare(p.size() - n, n, ext) == 0;
  };
  if (ends(".mp4")) return MovieFormat::kMp4;
  if (ends(".gif")) return MovieFormat::kGif;
  throw std::runtime_error("movie " + path + ": unknown format (use a .mp4 or .gif file name)");
}

std::string MovieWriter::Command(const std::string& path, int width, int height, double fps) {
  char input[160];
  std::snprintf(input, sizeof input,
                "ffmpeg -hide_banner -loglevel error -y -f rawvideo -pix_fmt rgb24 -s %dx%d "
                "-framerate %.6g -i - ",
                width, height, fps);
  std::string cmd = input;
  if (FormatFor(path) == MovieFormat::kMp4) {
    cmd += "-an -c:v libx264 -preset veryfast -crf 20 -pix_fmt yuv420p -movflags +faststart ";
  } else {
    // One palette per frame (stats_mode=single, new=1): streams without buffering the movie.
    cmd +=
        "-an -filter_complex "
        "'split[a][b];[a]palettegen=stats_mode=single[p];[b][p]paletteuse=new=1' -loop 0 ";
  }
  return cmd + "-f " + (FormatFor(path) == MovieFormat::kMp4 ? "mp4 " : "gif ") + ShellQuote(path);
}

MovieWriter::MovieWriter(const std::string& path, int width, int height, double fps)
    : path_(path), width_(width), height_(height) {
  const MovieFormat format = FormatFor(path);
  if (width < 2 || height < 2) throw std::runtime_error("movie " + path + ": image too small");
  if (format == MovieFormat::kMp4 && (width % 2 != 0 || height % 2 != 0)) {
    throw std::runtime_error("movie " + path +
                             ": MP4 (yuv420p) needs an even width and height, got " +
                             std::to_string(width) + "x" + std::to_string(height));
  }
  if (!(fps > 0 && fps <= 1000)) {
    throw std::runtime_error("movie " + path + ": frame rate must be in (0, 1000]");
  }
  const std::string cmd = Command(path, width, height, fps);
  std::fflush(nullptr);
  old_sigpipe_ = std::signal(SIGPIPE, SIG_IGN);
  sigpipe_saved_ = true;
  pipe_ = ::popen(cmd.c_str(), "w");
  if (pipe_ == nullptr) {
    std::signal(SIGPIPE, old_sigpipe_);
    sigpipe_saved_ = false;
    throw std::runtime_error("movie " + path + ": cannot start ffmpeg: " + std::strerror(errno));
  }
}

MovieWriter::~MovieWriter() {
  try {
    Close();
  } catch (...) {
  }
}

void MovieWriter::AddFrame(const Image& image) {
  if (pipe_ == nullptr) throw std::runtime_error("movie " + path_ + ": already closed");
  if (image.width != width_ || image.height != height_ ||
      image.rgb.size() != static_cast<std::size_t>(width_) * height_ * 3) {
    throw std::runtime_error("movie " + path_ + ": frame size differs from the movie's");
  }
  if (std::fwrite(image.rgb.data(), 1, image.rgb.size(), pipe_) != image.rgb.size()) {
    const int status = ::pclose(pipe_);
    pipe_ = nullptr;
    if (sigpipe_saved_) std::signal(SIGPIPE, old_sigpipe_);
    sigpipe_saved_ = false;
    const bool not_found = WIFEXITED(status) && WEXITSTATUS(status) == 127;
    throw std::runtime_error("movie " + path_ + ": ffmpeg " +
                             (not_found ? "not found (install ffmpeg)" : "stopped early"));
  }
  ++frames_;
}

void MovieWriter::Close() {
  if (pipe_ == nullptr) return;
  const int status = ::pclose(pipe_);
  pipe_ = nullptr;
  if (sigpipe_saved_) std::signal(SIGPIPE, old_sigpipe_);
  sigpipe_saved_ = false;
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    throw std::runtime_error("movie " + path_ + ": ffmpeg failed (exit status " +
                             std::to_string(code) + (code == 127 ? ", ffmpeg not found)" : ")"));
  }
}

}  // namespace rubble::render
