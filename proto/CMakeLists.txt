# Generated code lives only in the build tree.
duet_proto_library(NAME duet_foxglove_proto ROOT ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOS foxglove/CompressedImage.proto foxglove/RawImage.proto foxglove/FrameTransforms.proto foxglove/RawAudio.proto
         duet/v1/face.proto duet/v1/hardware_clock.proto)
duet_proto_library(NAME duet_devicelog_proto ROOT ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOS duet/devicelog/v1/devicelog.proto)
duet_proto_library(NAME duet_studio_proto ROOT ${CMAKE_CURRENT_SOURCE_DIR} GRPC
  PROTOS duet/v1/studio.proto duet/v1/generator.proto duet/v1/monitor.proto)
