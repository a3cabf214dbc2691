#include "actor/frame_writer.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <stdexcept>

#include "core/interop/mp4_faststart.h"

namespace lane {

struct FrameWriter::Impl {
  std::string dir, video;
  double fps;
  int scale;
  cv::VideoWriter writer;
};

FrameWriter::FrameWriter(const std::string& dir, const std::string& video, double fps, int scale)
    : impl_(new Impl{dir, video, fps, std::max(1, scale), {}}) {
  if (!dir.empty()) std::filesystem::create_directories(dir);
}

// The video is finished, then moved to fast start (moov first): a browser plays it while it loads.
FrameWriter::~FrameWriter() {
  if (!impl_->writer.isOpened()) return;
  impl_->writer.release();
  std::string error;
  if (!mp4_faststart_file(impl_->video, &error)) spdlog::warn("video left as written (moov last): {}", error);
}

void FrameWriter::write(const Observation& obs, const std::string& name) {
  if (obs.images.empty()) throw std::runtime_error("no images to write (env.render is false)");
  const int h = obs.height, w = obs.width;
  cv::Mat both(h, w * obs.n_cameras, CV_8UC3);
  for (int c = 0; c < obs.n_cameras; ++c) {
    cv::Mat cam(h, w, CV_8UC3, const_cast<uint8_t*>(obs.images.data()) + size_t(c) * h * w * 3);
    cam.copyTo(both(cv::Rect(c * w, 0, w, h)));
  }
  cv::cvtColor(both, both, cv::COLOR_RGB2BGR);
  if (impl_->scale > 1)
    cv::resize(both, both, cv::Size(), impl_->scale, impl_->scale, cv::INTER_NEAREST);
  if (!impl_->dir.empty()) {
    const std::string path = (std::filesystem::path(impl_->dir) / (name + ".png")).string();
    if (!cv::imwrite(path, both)) throw std::runtime_error("cannot write '" + path + "'");
  }
  if (!impl_->video.empty()) {
    if (!impl_->writer.isOpened()) {
      // H.264 (browsers play it) through OpenCV's FFmpeg backend and libx264; MPEG-4 part 2
      // where that encoder is missing (players such as VLC and mpv still read it).
      impl_->writer.open(impl_->video, cv::VideoWriter::fourcc('a', 'v', 'c', '1'), impl_->fps,
                         both.size());
      if (!impl_->writer.isOpened()) {
        spdlog::warn("no H.264 encoder: {} is MPEG-4 part 2 (mp4v), which browsers may not play",
                     impl_->video);
        impl_->writer.open(impl_->video, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), impl_->fps,
                           both.size());
      }
      if (!impl_->writer.isOpened())
        throw std::runtime_error("cannot open video '" + impl_->video + "'");
    }
    impl_->writer.write(both);
  }
}

}  // namespace lane
