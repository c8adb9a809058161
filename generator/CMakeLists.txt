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
