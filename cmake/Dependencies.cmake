# Every dependency is a Debian 12 package; ./duet installs them (see DEBIAN_PACKAGES there).
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(GTest CONFIG REQUIRED)

# LibTorch for the generator (Debian libtorch-dev, CPU). Its targets are linked only by
# generator/ and the generator's own tests.
find_package(Torch CONFIG REQUIRED)

pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
pkg_check_modules(HIDAPI REQUIRED IMPORTED_TARGET hidapi-hidraw)
pkg_check_modules(V4L2 REQUIRED IMPORTED_TARGET libv4l2)
pkg_check_modules(LTC REQUIRED IMPORTED_TARGET ltc)
pkg_check_modules(SOXR REQUIRED IMPORTED_TARGET soxr)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
# Checksums and chunk compression: zlib's CRC-32, OpenSSL's SHA-256, zstd and lz4 (frames).
pkg_check_modules(CRYPTO REQUIRED IMPORTED_TARGET libcrypto)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(EXPAT REQUIRED IMPORTED_TARGET expat)
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)
pkg_check_modules(IMOBILEDEVICE REQUIRED IMPORTED_TARGET libimobiledevice-1.0 libplist-2.0)

# Asio is header-only (Debian libasio-dev); standalone mode, no Boost.
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)
# websocketpp is header-only too (Debian libwebsocketpp-dev), used on standalone Asio.
find_path(WEBSOCKETPP_INCLUDE_DIR websocketpp/server.hpp REQUIRED)
add_library(duet_asio INTERFACE)
target_include_directories(duet_asio SYSTEM INTERFACE ${ASIO_INCLUDE_DIR})
target_compile_definitions(duet_asio INTERFACE ASIO_STANDALONE ASIO_NO_DEPRECATED)
