#include "generator/loader.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "generator/install_paths.h"

namespace duet::gen {
namespace {

using LoadFn = Generator* (*)(const char*, const char*, absl::Status*);

// DUET_GENERATOR_MODULE, else the installed module beside the executable (/usr/lib/duet for
// /usr/bin/duetd), else the build tree's.
std::string ModulePath() {
  if (const char* env = std::getenv("DUET_GENERATOR_MODULE"); env != nullptr && *env != '\0') return env;
#ifdef DUET_GENERATOR_MODULE_PATH
  return InstalledOr("lib/duet/libduet_generator_module.so", DUET_GENERATOR_MODULE_PATH);
#else
  return BesideInstall("lib/duet/libduet_generator_module.so");
#endif
}

// The module stays open for the life of the process: generators it made may live that long.
absl::StatusOr<LoadFn> OpenModule() {
  static std::mutex mu;
  static LoadFn load = nullptr;
  std::lock_guard<std::mutex> lock(mu);
  if (load != nullptr) return load;
  const std::string path = ModulePath();
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = ::dlerror();
    return absl::FailedPreconditionError(
        absl::StrCat("generator module ", path, " cannot be opened: ", why != nullptr ? why : "?"));
  }
  load = reinterpret_cast<LoadFn>(::dlsym(handle, "DuetGeneratorModuleLoad"));
  if (load == nullptr) {
    return absl::FailedPreconditionError(absl::StrCat("generator module ", path, " has no DuetGeneratorModuleLoad"));
  }
  return load;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Generator>> LoadGeneratorFromModule(const std::string& body_path,
                                                                    const std::string& face_path) {
  auto load = OpenModule();
  if (!load.ok()) return load.status();
  absl::Status status;
  Generator* g = (*load)(body_path.c_str(), face_path.c_str(), &status);
  if (g == nullptr) return status.ok() ? absl::InternalError("the generator module returned nothing") : status;
  return std::unique_ptr<Generator>(g);
}

}  // namespace duet::gen
