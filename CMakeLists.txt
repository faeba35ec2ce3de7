cmake_minimum_required(VERSION 3.20)
project(fccmesh VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(FCCMESH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FCCMESH_FUZZ "Build libFuzzer harnesses (clang only)" OFF)
option(FCCMESH_WERROR "Treat warnings as errors" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra -Wshadow -Wno-unused-parameter)
if(FCCMESH_WERROR)
  add_compile_options(-Werror)
endif()
add_compile_definitions(_POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)
if(FCCMESH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_library(MATH_LIB m)

include_directories(${CMAKE_SOURCE_DIR})

# Test time limits are generous and scaled by one factor: FCCMESH_TEST_SLOW (a whole number,
# -DFCCMESH_TEST_SLOW=4 or the environment variable at the first configure; default 1), times 3
# in a sanitizer build. The tests' own bounded waits read FCCMESH_TEST_SLOW and FCCMESH_SANITIZED
# when they run (docs/testing.md).
if(NOT DEFINED FCCMESH_TEST_SLOW)
  set(_slow 1)
  if(DEFINED ENV{FCCMESH_TEST_SLOW} AND "$ENV{FCCMESH_TEST_SLOW}" MATCHES "^[1-9][0-9]*$")
    set(_slow $ENV{FCCMESH_TEST_SLOW})
  endif()
  set(FCCMESH_TEST_SLOW ${_slow} CACHE STRING "Factor for the tests' time limits (a whole number >= 1)")
endif()
if(NOT FCCMESH_TEST_SLOW MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR "FCCMESH_TEST_SLOW must be a whole number >= 1, not '${FCCMESH_TEST_SLOW}'")
endif()
set(FCCMESH_TIMEOUT_FACTOR ${FCCMESH_TEST_SLOW})
if(FCCMESH_SANITIZE)
  math(EXPR FCCMESH_TIMEOUT_FACTOR "${FCCMESH_TIMEOUT_FACTOR} * 3")
endif()
# fccmesh_timeout(OUT s): s seconds (at least 120) scaled by the factor above.
function(fccmesh_timeout out seconds)
  if(seconds LESS 120)
    set(seconds 120)
  endif()
  math(EXPR _t "${seconds} * ${FCCMESH_TIMEOUT_FACTOR}")
  set(${out} ${_t} PARENT_SCOPE)
endfunction()

# fccmesh_test(NAME SOURCES a.c b.c LIBS x y [TIMEOUT s] [PARTS suffix=filter ...]): a cmocka
# test run by ctest (time limit: fccmesh_timeout of s, default 300). With PARTS, one ctest
# test NAME_suffix per part, each running the executable with its cmocka filter as argv[1]
# (the test's main passes it to cmocka_set_test_filter).
function(fccmesh_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;PARTS" ${ARGN})
  add_executable(test_${name} ${T_SOURCES})
  target_link_libraries(test_${name} PRIVATE ${T_LIBS} PkgConfig::CMOCKA ${MATH_LIB})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  fccmesh_timeout(_limit ${T_TIMEOUT})
  set(_names)
  if(T_PARTS)
    foreach(part ${T_PARTS})
      string(REPLACE "=" ";" _pf "${part}")
      list(GET _pf 0 _suffix)
      list(GET _pf 1 _filter)
      add_test(NAME ${name}_${_suffix} COMMAND test_${name} "${_filter}")
      list(APPEND _names ${name}_${_suffix})
    endforeach()
  else()
    add_test(NAME ${name} COMMAND test_${name})
    set(_names ${name})
  endif()
  set_tests_properties(${_names} PROPERTIES TIMEOUT ${_limit}
    ENVIRONMENT "FCCMESH_SOURCE_DIR=${CMAKE_SOURCE_DIR};FCCMESH_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endfunction()

# The version is written in two headers (base/version.h for the programs, the public
# proto/fccmesh.h for users); both must say project(VERSION).
foreach(_vh base/version.h proto/fccmesh.h)
  file(STRINGS ${CMAKE_SOURCE_DIR}/${_vh} _vl REGEX "#define FCCMESH_VERSION(_STRING)? \"")
  if(NOT _vl MATCHES "\"${PROJECT_VERSION}\"")
    message(FATAL_ERROR "${_vh} does not say version ${PROJECT_VERSION}: ${_vl}")
  endif()
endforeach()

enable_testing()

# Libraries in pipeline order (base/ first: every library links fcc_base); each folder owns its
# CMakeLists.txt.
foreach(dir base grid mesh march sim proto drivers daemon web tools bench tests)
  if(EXISTS ${CMAKE_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
include(cmake/install.cmake)
