# The Python binding against the real daemon, with Debian's python3 (numpy from python3-numpy;
# a python3 earlier on PATH, e.g. a pyenv one, may lack it).
find_program(FCCMESH_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
# Not in a sanitizer build: a sanitized libfccmesh cannot be loaded into an unsanitized python.
if(FCCMESH_DEBIAN_PYTHON AND NOT FCCMESH_SANITIZE)
  add_test(NAME python_binding COMMAND ${FCCMESH_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_binding.py)
  fccmesh_timeout(_limit 300)
  set_tests_properties(python_binding PROPERTIES TIMEOUT ${_limit} ENVIRONMENT
    "PYTHONPATH=${CMAKE_SOURCE_DIR}/python;FCCMESH_BIN_DIR=${CMAKE_BINARY_DIR}/bin;FCCMESH_LIBRARY_PATH=${CMAKE_BINARY_DIR}/lib;PYTHONDONTWRITEBYTECODE=1")
endif()
