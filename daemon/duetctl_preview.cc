#include "duetctl_preview.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "duet/v1/monitor.grpc.pb.h"
#include "duetctl_json.h"
#include "nlohmann/json.hpp"

namespace duet::ctl {

int PrintPreview(Context& c, const std::string& id) {
  v1::GetPreviewRequest req;
  req.set_take_id(id);
  v1::Preview p;
  auto ctx = Call();
  if (auto s = c.generator->GetPreview(ctx.get(), req, &p); !s.ok()) return Fail(s, c);
  if (c.json) {
    PrintJson(p);
    return 0;
  }
  for (const std::string& f : p.files()) std::cout << p.folder() << "/" << f << "\n";
  return 0;
}

int Preview(Context& c, const std::string& id, bool regenerate, uint64_t seed, bool cancel) {
  if (cancel) {
    v1::CancelJobRequest req;
    req.set_take_id(id);
    v1::PreviewJob j;
    auto ctx = Call();
    if (auto s = c.generator->CancelJob(ctx.get(), req, &j); !s.ok()) return Fail(s, c);
    const auto terminal = [](const v1::PreviewJob& x) {
      return x.state() == v1::JOB_STATE_DONE || x.state() == v1::JOB_STATE_FAILED || x.state() == v1::JOB_STATE_CANCELLED;
    };
    const bool was_terminal = terminal(j);
    if (!was_terminal) {
      // A running job stops at the sampler's next step: wait for it to say so.
      v1::WatchJobRequest w;
      w.set_take_id(id);
      auto wctx = Call(60);
      auto reader = c.generator->WatchJob(wctx.get(), w);
      v1::PreviewJob u;
      while (reader->Read(&u)) {
        j = u;
        if (terminal(j)) break;
      }
      wctx->TryCancel();
      (void)reader->Finish();
    }
    if (c.json) {
      PrintJson(j);
    } else if (j.state() == v1::JOB_STATE_CANCELLED && !was_terminal) {
      std::cout << id << "  preview cancelled\n";
    } else if (j.state() == v1::JOB_STATE_CANCELLED) {
      std::cout << id << "  preview was already cancelled\n";
    } else {
      std::cout << id << "  preview not cancelled: it is " << j.stage() << "\n";
    }
    return j.state() == v1::JOB_STATE_CANCELLED ? 0 : 1;
  }
  if (!regenerate) {
    v1::GetPreviewRequest req;
    req.set_take_id(id);
    v1::Preview p;
    auto ctx = Call();
    if (c.generator->GetPreview(ctx.get(), req, &p).ok()) return PrintPreview(c, id);
  }
  {
    v1::GenerateRequest req;
    req.set_take_id(id);
    req.set_regenerate(regenerate);
    req.set_seed(seed);
    v1::PreviewJob j;
    auto ctx = Call();
    // ALREADY_EXISTS: a job for this take is queued or running (the automatic one); watch it.
    if (auto s = c.generator->Generate(ctx.get(), req, &j); !s.ok() && s.error_code() != grpc::StatusCode::ALREADY_EXISTS) {
      return Fail(s, c);
    }
  }
  v1::WatchJobRequest req;
  req.set_take_id(id);
  grpc::ClientContext ctx;
  auto reader = c.generator->WatchJob(&ctx, req);
  v1::PreviewJob j;
  const bool tty = isatty(fileno(stderr)) != 0;
  while (reader->Read(&j)) {
    const int pct = static_cast<int>(j.progress() * 100);
    std::fprintf(stderr, "%s%-8s [%-30s] %3d%%%s", tty ? "\r" : "", j.stage().c_str(),
                 std::string(static_cast<size_t>(pct * 30 / 100), '#').c_str(), pct, tty ? "" : "\n");
    if (j.state() == v1::JOB_STATE_QUEUED && j.queue_position() > 0) std::fprintf(stderr, "  (%u ahead)", j.queue_position());
    std::fflush(stderr);
  }
  if (tty) std::fprintf(stderr, "\n");
  if (auto s = reader->Finish(); !s.ok()) return Fail(s, c);
  if (j.state() != v1::JOB_STATE_DONE) {
    std::fprintf(stderr, "duetctl: preview of %s %s%s%s\n", id.c_str(), j.stage().c_str(), j.error().empty() ? "" : ": ",
                 j.error().c_str());
    return 1;
  }
  std::fprintf(stderr, "preview of %s written in %.1f s\n", id.c_str(), j.elapsed_seconds());
  return PrintPreview(c, id);
}

int Snapshot(Context& c, const std::string& actor, const std::string& out, bool depth, int timeout_s) {
  auto stub = v1::Monitor::NewStub(c.channel);
  auto ctx = Call(timeout_s);
  v1::WatchFaceRequest req;
  req.set_actor(actor);
  auto reader = stub->WatchFace(ctx.get(), req);
  v1::FaceUpdate u;
  bool got = false;
  while (reader->Read(&u)) {
    if ((depth && u.has_depth()) || (!depth && u.has_color())) {
      got = true;
      ctx->TryCancel();
      break;
    }
  }
  const grpc::Status s = reader->Finish();
  if (!got) {
    if (s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
      std::fprintf(stderr, "duetctl: no %s preview of actor %s within %d s\n", depth ? "depth" : "color",
                   actor.c_str(), timeout_s);
      return 1;
    }
    return Fail(s, c);
  }
  const v1::PreviewImage& img = depth ? u.depth() : u.color();
  const std::string tmp = out + ".part";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    std::fprintf(stderr, "duetctl: cannot write %s: %s\n", tmp.c_str(), std::strerror(errno));
    return 1;
  }
  const bool written = std::fwrite(img.jpeg().data(), 1, img.jpeg().size(), f) == img.jpeg().size();
  if (std::fclose(f) != 0 || !written || std::rename(tmp.c_str(), out.c_str()) != 0) {
    std::fprintf(stderr, "duetctl: cannot write %s: %s\n", out.c_str(), std::strerror(errno));
    std::remove(tmp.c_str());
    return 1;
  }
  if (c.json) {
    // The update as protobuf's JSON maps it, less the picture (it is in the file).
    v1::FaceUpdate shown = u;
    if (shown.has_color()) shown.mutable_color()->clear_jpeg();
    if (shown.has_depth()) shown.mutable_depth()->clear_jpeg();
    nlohmann::json file;
    file = out;
    std::printf("{\"file\": %s, \"update\": %s}\n", file.dump().c_str(), duet::ctl::ToJson(shown, true).c_str());
  } else {
    std::printf("%s: actor %s %s frame %lld at %s, %ux%u (of %ux%u)", out.c_str(), actor.c_str(),
                depth ? "depth" : "color", static_cast<long long>(u.stream_frame()),
                u.has_timecode() ? u.timecode().label().c_str() : "no timecode", img.width(), img.height(),
                img.source_width(), img.source_height());
    if (depth) std::printf(", legend %u-%u mm", img.legend_min_mm(), img.legend_max_mm());
    std::printf("\n");
  }
  return 0;
}

}  // namespace duet::ctl
