# A C++17 program against the public header <fccmesh.h> and the shared libfccmesh (the
# header's extern "C" guards and self-containedness), run by ctest.
include(CheckLanguage)
check_language(CXX)
if(CMAKE_CXX_COMPILER)
  enable_language(CXX)
  add_executable(test_cxx_client test_cxx_client.cpp)
  set_target_properties(test_cxx_client PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
  # the installed layout: <fccmesh.h> on the include path, nothing else of the tree
  set_property(TARGET test_cxx_client PROPERTY INCLUDE_DIRECTORIES ${CMAKE_SOURCE_DIR}/proto)
  target_link_libraries(test_cxx_client PRIVATE fccmesh_shared)
  add_test(NAME cxx_client COMMAND test_cxx_client)
  fccmesh_timeout(_limit 120)
  set_tests_properties(cxx_client PROPERTIES TIMEOUT ${_limit} ENVIRONMENT "FCCMESH_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endif()
