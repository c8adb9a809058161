# The simulated studio: real implementations of the device interfaces on an injectable clock.
add_library(duet_sim STATIC burnin.cc livelink_app.cc sim.cc sim_backends.cc sim_camera.cc sim_config.cc sim_pcm.cc sim_phone.cc
            sim_seams.cc world.cc)
target_include_directories(duet_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_sim PUBLIC duet_drivers duet_skeleton duet_asio duet_jpeg spdlog::spdlog PkgConfig::LIBLO)
duet_warnings(duet_sim)
