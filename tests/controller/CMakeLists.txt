pkmd_add_test(gain_design_test SOURCES gain_design_test.cpp LIBS pkmd::control)
pkmd_add_test(controller_test SOURCES controller_test.cpp LIBS pkmd::control pkmd::sim pkmd::test_support)
pkmd_add_test(controller_config_test SOURCES controller_config_test.cpp LIBS pkmd::control pkmd::system)
target_compile_definitions(controller_config_test PRIVATE PKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
