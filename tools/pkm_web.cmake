# SPDX-License-Identifier: Apache-2.0
# pkm-web: the live web view; its page (web/) installs to share/pkmd/web, where the binary
# looks by default (--assets).
if(TARGET pkmd::web)
  add_executable(pkm-web pkm_web.cpp)
  target_link_libraries(pkm-web PRIVATE pkmd::web CLI11::CLI11 nlohmann_json::nlohmann_json pkmd_warnings)
  target_compile_definitions(pkm-web PRIVATE PKM_WEB_DEFAULT_ASSETS="${CMAKE_INSTALL_FULL_DATADIR}/pkmd/web")
  install(TARGETS pkm-web RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/web/index.html ${PROJECT_SOURCE_DIR}/web/pkm-web.js ${PROJECT_SOURCE_DIR}/web/pkm-web.css
          DESTINATION ${CMAKE_INSTALL_DATADIR}/pkmd/web)
endif()
