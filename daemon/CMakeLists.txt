add_library(duet_bundle STATIC
  bundle/bwf.cc
  bundle/compression.cc
  bundle/mcap.cc
  bundle/mcap_parse.cc
  bundle/mcap_reader.cc
  bundle/stream_sink.cc)
target_include_directories(duet_bundle PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_bundle PUBLIC duet_base PkgConfig::SNDFILE PRIVATE PkgConfig::ZSTD PkgConfig::LZ4)
duet_warnings(duet_bundle)

# The shoot around the takes (daemon/shoot/): the shot list and the SQLite take catalog.
add_library(duet_shoot STATIC shoot/sqlite.cc shoot/shot_list.cc shoot/catalog.cc shoot/coverage.cc)
target_include_directories(duet_shoot PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_shoot PUBLIC duet_base PkgConfig::SQLITE3 nlohmann_json::nlohmann_json)
duet_warnings(duet_shoot)

# The composition root of device backends (sim + hardware); the core only sees the registry.
add_library(duet_backends STATIC backends.cc)
target_include_directories(duet_backends PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_backends PUBLIC duet_drivers duet_sim)
duet_warnings(duet_backends)

# Tokens and roles (daemon/core/access.h): the daemon's policy and duetctl's `token new`.
add_library(duet_access STATIC core/access.cc)
target_include_directories(duet_access PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_access PUBLIC duet_base)
duet_warnings(duet_access)

# When a take may start and stop (core/take_times.h): the studio's rule, and duetctl's check of
# what the operator typed.
add_library(duet_take_times STATIC core/take_times.cc)
target_include_directories(duet_take_times PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(duet_take_times PUBLIC duet_base)
duet_warnings(duet_take_times)

add_library(duet_core STATIC
  core/paths.cc
  core/capture.cc
  core/device_log.cc
  core/events.cc
  core/foxglove_convert.cc
  core/health.cc
  core/meters.cc
  core/monitor.cc
  core/preview_image.cc
  core/readiness.cc
  core/request_log.cc
  core/house_clock.cc
  core/interact_export.cc
  core/live_mic.cc
  core/manifest.cc
  core/audio_writer.cc
  core/finalize.cc
  core/frame_writer.cc
  core/recorder.cc
  core/stream_writer.cc
  core/recovery.cc
  core/studio.cc
  core/studio_devices.cc
  core/studio_takes.cc
  core/studio_shoot.cc
  core/studio_disk.cc
  core/studio_session.cc
  core/studio_offload.cc
  core/offload.cc
  core/disk_guard.cc
  core/take_catalog.cc
  core/take.cc
  core/take_list.cc
  core/verify.cc)
target_link_libraries(duet_core PUBLIC duet_take_times)
target_link_libraries(duet_core PUBLIC duet_shoot duet_access duet_bundle duet_drivers duet_skeleton duet_foxglove_proto
                                       nlohmann_json::nlohmann_json PkgConfig::SOXR duet_jpeg spdlog::spdlog)
duet_warnings(duet_core)

# The studio's composition: the config file, and the studio built from it through the registry.
add_library(duet_config STATIC config.cc config_schema.cc studio_builder.cc)
target_link_libraries(duet_config PUBLIC duet_core duet_backends)
duet_warnings(duet_config)

# duet_preview: the post-take preview jobs. The generator they run comes from its shared module
# (generator/loader.h): nothing here links LibTorch.
add_library(duet_preview STATIC preview/preview_worker.cc)
target_link_libraries(duet_preview PUBLIC duet_core duet_generator_loader)
duet_warnings(duet_preview)

add_library(duet_service STATIC service/server.cc service/studio_service.cc service/studio_commands.cc service/generator_service.cc
                                 service/phones.cc service/vicon_triggers.cc service/monitor_service.cc service/access_check.cc
                                 service/foxglove_bridge.cc service/console.cc)
target_link_libraries(duet_service PUBLIC duet_core duet_preview duet_studio_proto gRPC::grpc++_reflection PRIVATE PkgConfig::CRYPTO)
duet_warnings(duet_service)

# The WebSocket transport of the Foxglove bridge: websocketpp 0.8 does not compile as C++20, so
# its one file is C++17 and its header holds only the standard library.
add_library(duet_websocket STATIC service/websocket_server.cc)
set_target_properties(duet_websocket PROPERTIES CXX_STANDARD 17)
target_include_directories(duet_websocket PRIVATE ${PROJECT_SOURCE_DIR})
target_include_directories(duet_websocket SYSTEM PRIVATE ${ASIO_INCLUDE_DIR} ${WEBSOCKETPP_INCLUDE_DIR})
target_compile_definitions(duet_websocket PRIVATE ASIO_STANDALONE _WEBSOCKETPP_CPP11_STL_)
find_package(Threads REQUIRED)
target_link_libraries(duet_websocket PRIVATE Threads::Threads)
duet_warnings(duet_websocket)
target_link_libraries(duet_service PRIVATE duet_websocket)

# Replay of device logs on a virtual clock (duetd --replay).
add_library(duet_replay STATIC replay/device_log_set.cc replay/faults.cc replay/original_phone_files.cc replay/replay.cc)
target_link_libraries(duet_replay PUBLIC duet_service duet_config)
duet_warnings(duet_replay)

add_executable(duetd duetd_main.cc)
target_link_libraries(duetd PRIVATE duet_service duet_config duet_replay CLI11::CLI11)
target_compile_definitions(duetd PRIVATE DUET_DEFAULT_MODEL_DIR="${PROJECT_SOURCE_DIR}/generator/models/default"
                                         DUET_DEFAULT_WEB_DIR="${PROJECT_SOURCE_DIR}/daemon/console")
duet_warnings(duetd)

add_executable(duetctl duetctl_main.cc duetctl_context.cc duetctl_preview.cc duetctl_monitor.cc duetctl_channel.cc duetctl_shoot.cc
                       duetctl_interrupt.cc)
target_link_libraries(duetctl PRIVATE duet_studio_proto duet_access duet_take_times CLI11::CLI11 nlohmann_json::nlohmann_json)
duet_warnings(duetctl)

# Tools.
add_executable(duet_ltc_gen tools/ltc_gen_main.cc)
target_link_libraries(duet_ltc_gen PRIVATE duet_bundle duet_drivers CLI11::CLI11)
duet_warnings(duet_ltc_gen)

# The dataset release (`./duet dataset build`).
add_library(duet_dataset STATIC dataset/dataset.cc)
target_link_libraries(duet_dataset PUBLIC duet_core)
duet_warnings(duet_dataset)
add_executable(duet_dataset_tool tools/dataset_main.cc)
set_target_properties(duet_dataset_tool PROPERTIES OUTPUT_NAME duet_dataset)
target_link_libraries(duet_dataset_tool PRIVATE duet_dataset CLI11::CLI11)
duet_warnings(duet_dataset_tool)

add_executable(duet_sim_takes tools/sim_takes_main.cc)
target_link_libraries(duet_sim_takes PRIVATE duet_config CLI11::CLI11)
duet_warnings(duet_sim_takes)
