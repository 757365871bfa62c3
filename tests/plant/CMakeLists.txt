pkmd_add_test(plant_test SOURCES plant_test.cpp LIBS pkmd::plant LABELS unit plant)
# Own binary: tests/support replaces malloc and operator new in it.
pkmd_add_test(plant_alloc_test SOURCES plant_alloc_test.cpp LIBS pkmd::plant pkmd::test_support LABELS unit plant)
