// The entry point of libduet_generator_module.so: the LibTorch generator in a shared module of its
// own, which duetd opens (generator/loader.h) only when it is to make previews.

#include "absl/status/status.h"
#include "generator/generator.h"

// Loads the models; on failure returns null and sets `*status`. The caller owns the result.
extern "C" __attribute__((visibility("default"))) duet::gen::Generator* DuetGeneratorModuleLoad(
    const char* body_path, const char* face_path, absl::Status* status) {
  auto g = duet::gen::Generator::Load(body_path, face_path);
  if (!g.ok()) {
    *status = g.status();
    return nullptr;
  }
  *status = absl::OkStatus();
  return g->release();
}
