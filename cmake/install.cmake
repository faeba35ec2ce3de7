# Installing and packaging: the programs, libfccmesh with its one public header and
# pkg-config file (proto/CMakeLists.txt), the man pages, the systemd unit with the installed
# path, the viewer bundle (web/CMakeLists.txt); `cpack -G DEB` builds a Debian package whose
# dependencies are the Debian package names of the shared libraries the programs link
# (dpkg-shlibdeps). Included last from the top-level CMakeLists.txt, once every target exists.
include(GNUInstallDirs)

# Programs: installed without a build-tree RPATH (they link the project's own code
# statically; libfccmesh users find it on the system path or through pkg-config).
set(_fccmesh_programs fccmeshd fccmesh-cat fccmesh-extract fccmesh-source fccmesh-pose)
foreach(p ${_fccmesh_programs})
  if(TARGET ${p})
    install(TARGETS ${p} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endforeach()

install(FILES ${CMAKE_SOURCE_DIR}/docs/fccmeshd.8 DESTINATION ${CMAKE_INSTALL_MANDIR}/man8)
install(FILES ${CMAKE_SOURCE_DIR}/docs/fccmesh-cat.1 ${CMAKE_SOURCE_DIR}/docs/fccmesh-extract.1
              ${CMAKE_SOURCE_DIR}/docs/fccmesh-source.1 ${CMAKE_SOURCE_DIR}/docs/fccmesh-pose.1
        DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

# The unit names the installed daemon, with the prefix of the install being made (cmake
# --install --prefix, or cpack's /usr), so it is written at install time; it goes where
# systemd looks for package units.
install(CODE "
  set(_bindir \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}\")
  file(READ \"${CMAKE_SOURCE_DIR}/daemon/fccmeshd.service.in\" _unit)
  string(REPLACE \"@FCCMESH_INSTALLED_BINDIR@\" \"\${_bindir}\" _unit \"\${_unit}\")
  file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/fccmeshd.service\" \"\${_unit}\")
  message(STATUS \"Installing: \$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/fccmeshd.service\")
")

set(CPACK_PACKAGE_NAME fccmesh)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "fccmesh developers <fccmesh@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "live fcc-lattice mesh daemon: sensor frames in, mesh deltas out")
set(CPACK_PACKAGE_DESCRIPTION "fccmeshd turns a live depth or slice stream (V4L2, libcamera, Kinect over libusb, recordings, a simulator) into a live triangle mesh on the face-centred cubic lattice and streams mesh deltas to remote clients; with fccmesh-cat, fccmesh-extract, fccmesh-source, fccmesh-pose, libfccmesh and the browser viewer.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS ON)
include(CPack)
