# duet_motion: BVH, kinematics and the paper's motion representation, plain C++ (the sim and
# the bundle exporter use it too). duet_generator: features, and, to come, the LibTorch models,
# samplers and training; LibTorch headers stay inside this folder.
add_library(duet_motion STATIC
  motion/bvh.cc
  motion/representation.cc
  motion/rotation.cc
  motion/studio_skeleton.cc)
target_include_directories(duet_motion PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_motion PUBLIC duet_base)
duet_warnings(duet_motion)

add_library(duet_generator STATIC features/mel.cc)
target_link_libraries(duet_generator PUBLIC duet_motion PkgConfig::SNDFILE)
duet_warnings(duet_generator)

# LibTorch (Debian libtorch-dev 1.13, CPU; found in cmake/Dependencies.cmake so tests can link
# it): only targets that link duet_generator_torch see its headers.
add_library(duet_generator_torch STATIC torch/attention.cc torch/diffusion.cc)
target_include_directories(duet_generator_torch PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_generator_torch PUBLIC ${TORCH_LIBRARIES})
target_compile_options(duet_generator_torch PRIVATE -Wno-unused-parameter)
