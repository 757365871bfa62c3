# SPDX-License-Identifier: Apache-2.0
# pkm-web: the live web view; its page (web/) installs to share/pkmd/web, where the binary
# looks by default (--assets: found from the binary's own location, tools/default_paths.hpp;
# from the build tree, the source's web/).
if(TARGET pkmd::web)
  add_executable(pkm-web pkm_web.cpp)
  target_link_libraries(pkm-web PRIVATE pkmd::web CLI11::CLI11 nlohmann_json::nlohmann_json pkmd_build_info pkmd_warnings)
  install(TARGETS pkm-web RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/web/index.html ${PROJECT_SOURCE_DIR}/web/pkm-web.js ${PROJECT_SOURCE_DIR}/web/pkm-web.css
          DESTINATION ${CMAKE_INSTALL_DATADIR}/pkmd/web)
endif()
