# duet_motion: the paper's motion representation, reading any skeleton and bringing it to the
# model frame, the label constraints, plain C++, on duet_skeleton (drivers/motion: BVH, rotations,
# the studio skeleton, actions, shared with the sim and the bundle exporter). duet_generator:
# features, data, rendering; LibTorch headers stay inside this folder.
add_library(duet_motion STATIC
  motion/conform.cc
  motion/constraints.cc
  motion/representation.cc
  motion/skeleton_map.cc)
target_include_directories(duet_motion PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_motion PUBLIC duet_skeleton duet_base)
duet_warnings(duet_motion)

add_library(duet_generator STATIC features/audio_io.cc features/blinks.cc features/mel.cc data/conversation.cc data/dataset.cc data/inspect.cc data/pose_vector.cc placement.cc render/png.cc
                                  render/preview.cc)
target_link_libraries(duet_generator PUBLIC duet_motion PkgConfig::SNDFILE PkgConfig::SOXR nlohmann_json::nlohmann_json ZLIB::ZLIB)
duet_warnings(duet_generator)

# LibTorch (Debian libtorch-dev 1.13, CPU; found in cmake/Dependencies.cmake so tests can link
# it): only targets that link duet_generator_torch see its headers.
add_library(duet_generator_torch STATIC
  torch/attention.cc
  torch/common.cc
  torch/diffusion.cc
  torch/eval.cc
  torch/generator.cc
  torch/metrics.cc
  torch/models.cc
  torch/train.cc
  torch/training_data.cc)
target_include_directories(duet_generator_torch PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_generator_torch PUBLIC duet_generator ${TORCH_LIBRARIES})
target_compile_options(duet_generator_torch PRIVATE -Wno-unused-parameter)
# The static pieces the shared module below is made of are position-independent.
set_target_properties(duet_motion duet_generator duet_generator_torch PROPERTIES POSITION_INDEPENDENT_CODE ON)

# libduet_generator_module.so: the LibTorch generator as a module duetd opens only to make
# previews (generator/loader.h), so that nothing else in the daemon, its tests or a replay pays
# LibTorch's start-up. duet_generator_loader opens it; it never sees LibTorch.
add_library(duet_generator_module MODULE torch/module.cc)
target_link_libraries(duet_generator_module PRIVATE duet_generator_torch)
set_target_properties(duet_generator_module PROPERTIES CXX_VISIBILITY_PRESET hidden)
add_library(duet_generator_loader STATIC loader.cc)
target_link_libraries(duet_generator_loader PUBLIC duet_generator PRIVATE ${CMAKE_DL_LIBS})
target_compile_definitions(duet_generator_loader PRIVATE DUET_GENERATOR_MODULE_PATH="$<TARGET_FILE:duet_generator_module>")
add_dependencies(duet_generator_loader duet_generator_module)
duet_warnings(duet_generator_loader)

# duet_gen: train, generate, eval and bench from the command line (./duet train|generate|...).
add_executable(duet_gen tools/duet_gen_main.cc)
target_link_libraries(duet_gen PRIVATE duet_generator_torch CLI11::CLI11)
target_compile_definitions(duet_gen PRIVATE DUET_DEFAULT_MODEL_DIR="${PROJECT_SOURCE_DIR}/generator/models/default"
                                           DUET_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
duet_warnings(duet_gen)
