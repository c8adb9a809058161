add_library(duet_bundle STATIC
  bundle/bwf.cc
  bundle/mcap.cc)
target_include_directories(duet_bundle PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_bundle PUBLIC duet_base PkgConfig::SNDFILE)
duet_warnings(duet_bundle)
