# `./duet package`: the Debian package (CPack), installing to /usr. docs/packaging.md.
include(GNUInstallDirs)

install(TARGETS duetd duetctl duet_gen RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The LibTorch generator module duetd opens for previews (generator/loader.h finds it beside the
# executable: /usr/bin/../lib/duet).
install(TARGETS duet_generator_module LIBRARY DESTINATION lib/duet)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/daemon/console/ DESTINATION ${CMAKE_INSTALL_DATADIR}/duet/web)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/generator/models/default DESTINATION ${CMAKE_INSTALL_DATADIR}/duet/models
        FILES_MATCHING PATTERN "*.pt" PATTERN "*.json" PATTERN "*.md")
# Debian 12 keeps units and udev rules under /lib (one tree with /usr/lib on a merged system).
install(FILES ${PROJECT_SOURCE_DIR}/deploy/duetd.service DESTINATION /lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/99-duet.rules DESTINATION /lib/udev/rules.d RENAME 60-duet.rules)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/duetd.example.json DESTINATION /etc/duet RENAME duetd.json)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/duetctl.bash-completion DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME duetctl)

# Man pages and the changelog, compressed as Debian wants them (gzip -9n: no name, no date).
set(DUET_PACKAGE_DOCS ${PROJECT_BINARY_DIR}/package-docs)
set(DUET_COMPRESSED)
foreach(src man/duetd.1 man/duetctl.1 man/duet_gen.1 debian/changelog)
  get_filename_component(name ${src} NAME)
  set(out ${DUET_PACKAGE_DOCS}/${name}.gz)
  add_custom_command(OUTPUT ${out}
                     COMMAND ${CMAKE_COMMAND} -E make_directory ${DUET_PACKAGE_DOCS}
                     COMMAND gzip -9n -c ${PROJECT_SOURCE_DIR}/deploy/${src} > ${out}
                     DEPENDS ${PROJECT_SOURCE_DIR}/deploy/${src} VERBATIM)
  list(APPEND DUET_COMPRESSED ${out})
endforeach()
add_custom_target(duet_package_docs ALL DEPENDS ${DUET_COMPRESSED})
install(FILES ${DUET_PACKAGE_DOCS}/duetd.1.gz ${DUET_PACKAGE_DOCS}/duetctl.1.gz ${DUET_PACKAGE_DOCS}/duet_gen.1.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${DUET_PACKAGE_DOCS}/changelog.gz ${PROJECT_SOURCE_DIR}/deploy/debian/copyright
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/duet)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME duet)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_OUTPUT_FILE_PREFIX ${PROJECT_BINARY_DIR})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # duet_<version>_<arch>.deb
set(CPACK_STRIP_FILES ON)
set(CPACK_PACKAGE_CONTACT "The Duet engineers <duet@example.org>")
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "The Duet engineers <duet@example.org>")
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "two-person performance-capture studio daemon")
# The long description (CPack puts the summary above it as the synopsis line).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "duetd runs a capture studio for two actors: house timecode (LTC, MTC, HID),
head rigs (V4L2 video and depth), ALSA microphones, a Vicon mocap stream and
Live Link Face phones. It starts and stops every take on one shared timecode
and writes a synced bundle per take (MCAP, Broadcast WAV, exports). duetctl is
its console; duet_gen trains and runs the preview generator.")
# Shared-library dependencies from dpkg-shlibdeps; adduser for the postinst.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "usbmuxd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/deploy/debian/postinst ${PROJECT_SOURCE_DIR}/deploy/debian/prerm
    ${PROJECT_SOURCE_DIR}/deploy/debian/postrm ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
