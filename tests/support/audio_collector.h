#pragma once
// A StreamOutput that keeps every audio period an audio device pushes (the device tests drive
// devices without a studio core).

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "duet/drivers/device.h"

namespace duet::testing {

class AudioCollector final : public StreamOutput {
 public:
  void PushImage(std::shared_ptr<const ImageFrame>) override {}
  void PushMocap(std::shared_ptr<const MocapObjectsFrame>) override {}
  void PushFace(std::shared_ptr<const FaceFrame>) override {}
  void PushAudio(std::shared_ptr<const CapturedAudio> a) override {
    std::lock_guard<std::mutex> lock(mu_);
    blocks_.push_back(std::move(a));
  }
  void ReportFault(const std::string&, bool) override {}
  std::vector<std::shared_ptr<const CapturedAudio>> blocks() const {
    std::lock_guard<std::mutex> lock(mu_);
    return blocks_;
  }

 private:
  mutable std::mutex mu_;
  std::vector<std::shared_ptr<const CapturedAudio>> blocks_;
};

}  // namespace duet::testing
