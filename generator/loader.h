#pragma once
// The preview generator from its shared module (libduet_generator_module.so, LibTorch and the
// models' code), opened on the first load, so that a process that makes no preview (a replay, a
// studio without a model) never loads LibTorch, whose start-up alone costs most of a second.
//
// The module is the file named by DUET_GENERATOR_MODULE when set, else the one this build made,
// else lib/duet/libduet_generator_module.so beside the executable's bin/ (an installed duetd).

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "generator/generator.h"

namespace duet::gen {

// As Generator::Load; FAILED_PRECONDITION naming the module when it cannot be opened.
absl::StatusOr<std::unique_ptr<Generator>> LoadGeneratorFromModule(const std::string& body_path,
                                                                    const std::string& face_path);

}  // namespace duet::gen
