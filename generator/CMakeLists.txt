# The generator. Today: motion (BVH, FK, the paper's representation) and audio features, in
# plain C++. LibTorch (models, samplers, training) will live here and only here.
add_library(duet_generator STATIC
  features/mel.cc
  motion/bvh.cc
  motion/representation.cc
  motion/rotation.cc)
target_include_directories(duet_generator PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_generator PUBLIC duet_base PkgConfig::SNDFILE)
duet_warnings(duet_generator)
