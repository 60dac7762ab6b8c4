// Streams frames to the ffmpeg command-line tool through a pipe: MP4 (H.264, yuv420p) or GIF.
// Frames go straight to ffmpeg's stdin as raw RGB, so memory does not grow with the frame count.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include "rubble/render/image.hpp"

namespace rubble::render {

enum class MovieFormat { kMp4, kGif };

class MovieWriter {
 public:
  // Starts `ffmpeg` writing `path` (format from the extension: .mp4 or .gif, case-insensitive).
  // MP4 needs even width and height. Throws std::runtime_error (unknown extension, odd size,
  // ffmpeg cannot be started).
  MovieWriter(const std::string& path, int width, int height, double fps);
  ~MovieWriter();  // closes without throwing
  MovieWriter(const MovieWriter&) = delete;
  MovieWriter& operator=(const MovieWriter&) = delete;

  // Appends one frame (same size as given to the constructor). Throws std::runtime_error when
  // ffmpeg has gone away.
  void AddFrame(const Image& image);
  // Waits for ffmpeg to finish the file. Throws std::runtime_error when it failed.
  void Close();

  std::int64_t FramesWritten() const { return frames_; }
  const std::string& path() const { return path_; }

  // The format for a file name, or throws std::runtime_error naming the supported extensions.
  static MovieFormat FormatFor(const std::string& path);
  // The shell command used to run ffmpeg (for docs and error messages).
  static std::string Command(const std::string& path, int width, int height, double fps);

 private:
  std::string path_;
  int width_ = 0, height_ = 0;
  std::FILE* pipe_ = nullptr;
  std::int64_t frames_ = 0;
  bool sigpipe_saved_ = false;
  void (*old_sigpipe_)(int) = nullptr;  // SIGPIPE is ignored while ffmpeg runs
};

}  // namespace rubble::render
