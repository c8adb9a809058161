cmake_minimum_required(VERSION 3.25)
project(duet VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(DUET_BUILD_TESTS "Build the test suites" ON)
# libFuzzer builds (clang): every target instrumented with ASan and UBSan, the fuzz targets
# linked with libFuzzer (tests/fuzz/README in docs/fuzzing.md). Off: the same targets link a plain
# driver that runs them over their corpus, as ctest's Fuzz* regression tests.
option(DUET_FUZZ "Build the fuzz targets with libFuzzer, ASan and UBSan (clang)" OFF)
if(DUET_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DUET_FUZZ needs clang: -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=address,undefined -fsanitize=fuzzer-no-link -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)
include(cmake/ProtoLibrary.cmake)

add_subdirectory(proto)
add_subdirectory(drivers)
add_subdirectory(generator)
add_subdirectory(sim)
add_subdirectory(daemon)
include(cmake/Package.cmake)
if(DUET_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
