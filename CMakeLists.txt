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

# fccmesh_test(NAME SOURCES a.c b.c LIBS x y [TIMEOUT s]): a cmocka test run by ctest.
function(fccmesh_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  add_executable(test_${name} ${T_SOURCES})
  target_link_libraries(test_${name} PRIVATE ${T_LIBS} PkgConfig::CMOCKA ${MATH_LIB})
  add_test(NAME ${name} COMMAND test_${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT}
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
