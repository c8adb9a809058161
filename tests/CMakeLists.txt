include(GoogleTest)

# One executable per tier; each test is registered with ctest by gtest discovery.
function(duet_test_tier name)
  cmake_parse_arguments(ARG "SERIAL" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DUET_BINARY_DIR="${PROJECT_BINARY_DIR}")
  duet_warnings(${name})
  # A hung test fails in minutes rather than holding CI (the slowest passes in about two).
  if(ARG_SERIAL)
    # Heavy on the CPU (generation): alone, so the simulated studios of other tests keep time.
    gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" RUN_SERIAL TRUE TIMEOUT 420 DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT 420 DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

duet_test_tier(duet_unit_tests
  SOURCES unit/timecode_test.cc unit/clock_fit_test.cc unit/checksum_test.cc
          unit/mcap_test.cc unit/bwf_test.cc unit/vicon_test.cc unit/config_test.cc
          unit/motion_test.cc unit/mel_test.cc unit/sim_clock_test.cc
          unit/timecode_parsers_test.cc unit/house_clock_test.cc unit/live_mic_test.cc
          unit/frame_index_test.cc unit/sample_index_test.cc unit/counter_anchor_test.cc unit/cut_test.cc unit/ltc_output_test.cc
          unit/studio_wiring_test.cc unit/v4l2_test.cc support/fake_v4l2.cc unit/vicon_trigger_test.cc
          unit/readiness_test.cc unit/usb_sound_card_test.cc unit/monitor_test.cc unit/manifest_test.cc unit/device_log_test.cc unit/virtual_clock_test.cc
          unit/generator_loader_test.cc unit/timecode_replay_test.cc unit/access_test.cc unit/blinks_test.cc unit/take_times_test.cc unit/config_schema_test.cc unit/raster_test.cc unit/export_audio_test.cc
  LIBS duet_config duet_generator duet_generator_loader PkgConfig::TURBOJPEG
  LABELS unit)

# The shoot's stores: the shot list's parser and the SQLite catalog, on real files.
duet_test_tier(duet_shoot_tests
  SOURCES unit/shot_list_test.cc unit/catalog_test.cc unit/take_name_test.cc unit/offload_test.cc
  LIBS duet_core
  LABELS unit)

duet_test_tier(duet_sim_tests
  SOURCES sim/take_test.cc sim/daemon_test.cc sim/commands_test.cc sim/shoot_test.cc sim/offload_test.cc sim/dataset_test.cc sim/docs_test.cc sim/mocap_flood_test.cc sim/ready_to_roll_test.cc sim/device_log_test.cc
  LIBS duet_config duet_dataset duet_motion duet_studio_proto PkgConfig::TURBOJPEG
  LABELS sim)

# A fake camera re-plugged mid-take: its re-learnt clock line may slip more than the one frame
# the test allows when the generator's training tests load both cores beside it (seen once in
# 211 tests under ctest -j2), so alone.
duet_test_tier(duet_v4l2_take_tests SERIAL
  SOURCES sim/v4l2_take_test.cc support/fake_v4l2.cc
  LIBS duet_config duet_motion PkgConfig::TURBOJPEG
  LABELS sim)

# Real alsa-lib: the file plugin (fast) and jackd's dummy driver (real time, alone so that other
# tests do not load the CPU under its timing).
duet_test_tier(duet_alsa_tests SERIAL
  SOURCES sim/alsa_ltc_test.cc sim/alsa_jack_test.cc
  LIBS duet_config duet_replay
  LABELS sim)
add_dependencies(duet_alsa_tests duet_ltc_gen duetd)

# Replay of device logs on virtual time: the live take it records first keeps real time, alone.
duet_test_tier(duet_replay_tests SERIAL
  SOURCES sim/replay_test.cc sim/v4l2_replay_test.cc sim/phone_replay_test.cc sim/replay_memory_test.cc
          support/fake_v4l2.cc
  LIBS duet_replay PkgConfig::TURBOJPEG PkgConfig::LIBLO
  LABELS replay)
# ReplayMemoryTest runs `duetd --replay` as a child process to read its peak memory.
add_dependencies(duet_replay_tests duetd)

# Records the checked-in logs of tests/replay/ (README.md there).
add_executable(duet_record_replay_log replay/record_log.cc)
target_link_libraries(duet_record_replay_log PRIVATE duet_service duet_config CLI11::CLI11)
target_compile_definitions(duet_record_replay_log PRIVATE DUET_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
duet_warnings(duet_record_replay_log)

# Capture under load (both cores busy): alone.
duet_test_tier(duet_throughput_tests SERIAL
  SOURCES sim/throughput_test.cc
  LIBS duet_config
  LABELS sim)

# The post-take preview against the committed default model (opens the LibTorch module, so apart).
duet_test_tier(duet_preview_tests SERIAL
  SOURCES sim/preview_test.cc
  LIBS duet_preview duet_config duet_service
  LABELS sim)
add_dependencies(duet_sim_tests duetd duetctl)

duet_test_tier(duet_api_tests
  SOURCES api/studio_service_test.cc api/vicon_triggers_test.cc api/phone_test.cc api/monitor_test.cc api/security_test.cc api/console_test.cc
  LIBS duet_service duet_config PkgConfig::LIBLO
  LABELS api)

# Health and reflection seen from outside, with Debian's python3-grpcio (see ./duet's packages).
add_test(NAME api.IntrospectionFromPython
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/api/introspection_test.py ${PROJECT_BINARY_DIR})
set_tests_properties(api.IntrospectionFromPython PROPERTIES LABELS api TIMEOUT 60)

# The live studio in Foxglove, seen by a real WebSocket client (Debian's python3-websockets).
add_test(NAME api.FoxgloveLiveFromPython
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/api/foxglove_test.py ${PROJECT_BINARY_DIR})
set_tests_properties(api.FoxgloveLiveFromPython PROPERTIES LABELS api TIMEOUT 120)

# A take on LTC and ALSA microphones in real time: jackd's dummy driver, the ALSA jack plugin,
# one JACK client (python3-jack-client) writing LTC and speech sample-synchronously.
add_test(NAME sim.LtcTakeOnJackDummy
         COMMAND /usr/bin/python3 -W ignore ${CMAKE_CURRENT_SOURCE_DIR}/sim/ltc_take_test.py ${PROJECT_BINARY_DIR})
set_tests_properties(sim.LtcTakeOnJackDummy PROPERTIES LABELS sim TIMEOUT 180 RUN_SERIAL TRUE
                     SKIP_RETURN_CODE 77)
# The same with the LTC also on a third input of each microphone PCM: the cut on its sample clock.
add_test(NAME sim.LtcTakeOnJackDummyMicsLtc
         COMMAND /usr/bin/python3 -W ignore ${CMAKE_CURRENT_SOURCE_DIR}/sim/ltc_take_test.py ${PROJECT_BINARY_DIR}
                 --mics-ltc)
set_tests_properties(sim.LtcTakeOnJackDummyMicsLtc PROPERTIES LABELS sim TIMEOUT 180 RUN_SERIAL TRUE
                     SKIP_RETURN_CODE 77)

# The Debian package installed, run as its unit runs duetd, used, removed (root only: CI is).
add_test(NAME package.InstallRunRemove
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/package_test.sh ${PROJECT_BINARY_DIR})
set_tests_properties(package.InstallRunRemove PROPERTIES LABELS package TIMEOUT 900 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)

# Benchmarks: run by hand (./duet bench), never as tests.
add_executable(duet_bench_sync bench/sync_bench.cc)
target_link_libraries(duet_bench_sync PRIVATE duet_config CLI11::CLI11)
duet_warnings(duet_bench_sync)
add_executable(duet_bench_throughput bench/throughput_bench.cc)
target_link_libraries(duet_bench_throughput PRIVATE duet_config CLI11::CLI11)
duet_warnings(duet_bench_throughput)
add_executable(duet_bench_catalog bench/catalog_bench.cc)
target_link_libraries(duet_bench_catalog PRIVATE duet_core duet_studio_proto CLI11::CLI11)
duet_warnings(duet_bench_catalog)
add_executable(duet_bench_kill bench/kill_bench.cc)
target_link_libraries(duet_bench_kill PRIVATE duet_core CLI11::CLI11)
target_compile_definitions(duet_bench_kill PRIVATE DUET_BINARY_DIR="${PROJECT_BINARY_DIR}")
target_include_directories(duet_bench_kill PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(duet_bench_kill duetd duetctl)
duet_warnings(duet_bench_kill)
# The kill loop, a few kills, as a test of recovery (its loss figure is the bench's business).
add_test(NAME sim.KillLoop COMMAND duet_bench_kill --kills 3 --seed 7)
set_tests_properties(sim.KillLoop PROPERTIES LABELS sim TIMEOUT 180)
add_executable(duet_bench_monitor bench/monitor_bench.cc)
target_link_libraries(duet_bench_monitor PRIVATE duet_service duet_config CLI11::CLI11)
duet_warnings(duet_bench_monitor)

# LibTorch pieces of the generator in an executable of their own (slow headers stay there).
duet_test_tier(duet_generator_tests
  SOURCES unit/generator_torch_test.cc unit/generator_model_test.cc unit/generator_metrics_test.cc
  LIBS duet_generator_torch duet_bundle
  LABELS unit)
target_compile_options(duet_generator_tests PRIVATE -Wno-unused-parameter)

# Two short simulated training takes, each verified by the tool itself.
add_test(NAME sim.SimTakesToolRecordsVerifiedTakes
         COMMAND sh -c "rm -rf sim-takes && $<TARGET_FILE:duet_sim_takes> --takes 2 --seconds 3 --out sim-takes --seed 5"
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# (The tool exits non-zero when a take does not complete or verify.)
set_tests_properties(sim.SimTakesToolRecordsVerifiedTakes PROPERTIES LABELS sim TIMEOUT 120
                     FAIL_REGULAR_EXPRESSION "FAILED")

add_subdirectory(fuzz)
