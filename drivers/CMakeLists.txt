# duet_base: value types and OS wrappers every module uses (time, timecode, clock fits, files,
# checksums, rings). duet_drivers: device interfaces and the real backends.
add_library(duet_base STATIC
  base/audio_format.cc
  base/checksum.cc
  base/clock.cc
  base/device.cc
  base/file.cc
  base/process.cc
  base/status.cc
  base/timecode.cc)
target_include_directories(duet_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(duet_base PUBLIC absl::status absl::statusor absl::strings
                                       absl::str_format Threads::Threads
                              PRIVATE ZLIB::ZLIB PkgConfig::CRYPTO)
# Position-independent: the generator's shared module links it (generator/CMakeLists.txt).
set_target_properties(duet_base PROPERTIES POSITION_INDEPENDENT_CODE ON)
duet_warnings(duet_base)

# duet_time: the time maths, pure (no clock reads, no I/O), as liblsl keeps its time
# post-processing apart from transport: clock fits and timelines, a device counter's index
# (wraps, jumps, restarts) and its anchor across restarts, the cut and slot grid, timecode labels
# and the LTC frame line. Headers under duet/time/.
add_library(duet_time STATIC time/clock_fit.cc time/cut.cc time/fields.cc time/frame_index.cc time/ltc_line.cc time/sample_index.cc
                      time/timeline.cc)
target_include_directories(duet_time PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(duet_time PUBLIC duet_base absl::status absl::statusor PRIVATE absl::strings absl::str_format)
duet_warnings(duet_time)

# duet_skeleton: BVH reading and writing, rotations, the studio skeleton and the action labels
# (duet/motion/*.h), plain C++: the bundle exporter, the sim and the generator all build on it.
add_library(duet_skeleton STATIC motion/actions.cc motion/bvh.cc motion/rotation.cc motion/studio_skeleton.cc)
target_include_directories(duet_skeleton PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(duet_skeleton PUBLIC duet_base absl::status absl::statusor PRIVATE absl::strings)
# Position-independent: the generator's shared module links it, as duet_base.
set_target_properties(duet_skeleton PROPERTIES POSITION_INDEPENDENT_CODE ON)
duet_warnings(duet_skeleton)

# duet_jpeg: the one libturbojpeg wrapper (duet/base/jpeg.h), for the V4L2 encoder, the sim's
# frames and the monitor's previews.
add_library(duet_jpeg STATIC base/jpeg.cc)
target_include_directories(duet_jpeg PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(duet_jpeg PUBLIC absl::status absl::statusor absl::function_ref PRIVATE absl::strings PkgConfig::TURBOJPEG)
duet_warnings(duet_jpeg)

add_library(duet_drivers STATIC
  alsa/backend.cc
  alsa/cards.cc
  alsa/mics_device.cc
  alsa/pcm_block.cc
  alsa/pcm_capture.cc
  base/device_log.cc
  base/replay.cc
  livelink/afc.cc
  livelink/backend.cc
  livelink/csv.cc
  livelink/osc_reply.cc
  livelink/packet.cc
  livelink/phone_device.cc
  probe.cc
  registry.cc
  timecode/backend.cc
  timecode/hid_device.cc
  timecode/hid_report.cc
  timecode/ltc_device.cc
  timecode/mtc_device.cc
  timecode/ltc_decoder.cc
  timecode/ltc_encoder.cc
  timecode/ltc_output.cc
  timecode/ltc_output_planner.cc
  timecode/mtc_parser.cc
  usb/sysfs.cc
  usb/usb.cc
  vicon/backend.cc
  vicon/capture_trigger.cc
  vicon/object_stream.cc
  vicon/object_stream_receiver.cc
  vicon/vicon_device.cc
  v4l2/backend.cc
  v4l2/jpeg.cc
  v4l2/node.cc
  v4l2/nodes.cc
  v4l2/rig_device.cc
  v4l2/syscalls.cc
  v4l2/uvc_meta.cc)
target_link_libraries(duet_drivers PUBLIC duet_base duet_time duet_jpeg duet_devicelog_proto duet_asio spdlog::spdlog nlohmann_json::nlohmann_json
                                   PRIVATE PkgConfig::ALSA PkgConfig::LTC PkgConfig::HIDAPI PkgConfig::LIBUSB PkgConfig::EXPAT PkgConfig::LIBLO
                                           PkgConfig::IMOBILEDEVICE)
duet_warnings(duet_drivers)
